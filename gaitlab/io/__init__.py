"""Readers and writers, one module per format. Units and axes are converted here, once."""
