"""The synthetic gait lab: sessions written as real files, with their answers known.

- :func:`write_session` — a complete session (static, functional, calibration, walking,
  perturbation and slip trials; plates; pressure films; ``session.toml``) and its truth;
- :func:`demo_walk`, :func:`write_demo_session` — a small two-plate walk for quick checks;
- :mod:`.walker` — the 15-segment walker with exact kinematics and consistent ground reactions.
"""
from .plates import PlateTruth, demo_walk, plate_channels, write_demo_session
from .session import LabConfig, write_session
from .walker import WalkerParams, generate_walk

__all__ = ["write_session", "LabConfig", "WalkerParams", "generate_walk", "demo_walk",
           "write_demo_session", "plate_channels", "PlateTruth"]
