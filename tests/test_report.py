"""Reports: built from the results on disk, every section whose data exist, self-contained
HTML with escaped text, a safe output folder for a hostile subject id, a PDF with pages of
extractable text; `gaitlab report` rebuilds them without recomputing."""
from __future__ import annotations

import re

import pytest

from gaitlab.cli import main
from gaitlab.pipeline import run
from gaitlab.synth import LabConfig, write_session

EVIL = "<script>alert(1)</script>"


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("rep")
    d = write_session(root / "session", seed=2, lab=LabConfig(n_walks=1), special_trials=False,
                      subject_id=EVIL, session_id="../../escape")
    out = root / "out"
    [r] = run(d, out)
    return out, r.out


def test_output_folder_is_safe(results):
    out, session_out = results
    assert session_out.resolve().is_relative_to(out.resolve())
    assert "<" not in session_out.name and ".." not in session_out.parts


def test_report_sections_escaping_and_no_external_url(results):
    out, session_out = results
    assert main(["report", str(session_out)]) == 0
    html = (session_out / "report.html").read_text(encoding="utf-8")
    for section in ("Subject and session", "Data quality", "Spatiotemporal", "Kinematics and kinetics",
                    "Balance", "Pressure", "Provenance"):
        assert f">{section}</h2>" in html, section
    assert EVIL not in html and "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert "<script" not in html.lower()
    assert not re.search(r"(?:src|href)\s*=\s*['\"]?(?:https?:)?//", html, re.I)
    assert "http://" not in html and "https://" not in html
    alts = re.findall(r"<img alt='([^']*)' src='data:image/png;base64,", html)
    expected = ("Joint and segment angles", "Internal joint moments", "Whole-body angular momentum",
                "Foot-placement limits", "Peak pressure per foot", "Contact model against the plate")
    assert len(alts) == len(expected) and all(a.startswith(e) for a, e in zip(alts, expected)), alts
    assert "the six regions" in alts[2]                         # WBAM with its regions shaded


def test_pdf_pages_and_text(results):
    from pypdf import PdfReader
    _, session_out = results
    reader = PdfReader(session_out / "report.pdf")
    assert len(reader.pages) >= 5
    text = "\n".join(p.extract_text() for p in reader.pages)
    for words in ("Gait report", "Data quality", "Spatiotemporal", "walking speed", "Provenance", "hip sagittal"):
        assert words in text, words
    assert EVIL in text           # the PDF shows the id as text (nothing to execute there)


def test_report_of_a_folder_without_results(tmp_path):
    assert main(["report", str(tmp_path)]) == 2
