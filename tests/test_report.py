"""Reports: built from the results on disk, every section whose data exist, self-contained
HTML with escaped text, a safe output folder for a hostile subject id, a PDF with pages of
extractable text; `gaitlab report` rebuilds them without recomputing."""
from __future__ import annotations

import re

import numpy as np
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
    figures = re.findall(r"<img alt='([^']*)' src='data:image/svg\+xml;base64,([^']*)'", html)
    alts = [a for a, _ in figures]
    expected = ("Joint and segment angles", "Internal joint moments", "Whole-body angular momentum",
                "Foot-placement limits", "Peak pressure per foot", "Contact model against the plate")
    assert len(alts) == len(expected) and all(a.startswith(e) for a, e in zip(alts, expected)), alts
    assert "the six regions" in alts[2]                         # WBAM with its regions shaded
    # vectors with their text as text (svg.fonttype none), no script, no reference outside
    import base64
    svg = base64.b64decode(figures[0][1]).decode("utf-8")
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg and ">hip sagittal</text>" in svg
    assert "<script" not in svg and not re.search(r"(?:xlink:)?href=['\"](?!#|data:)", svg)


def test_spatiotemporal_caption_names_a_treadmill_belt(results, tmp_path):
    """Where the session walked on a treadmill (metrics.csv has ``treadmill_belt_speed``) the
    spatiotemporal table's caption gives each trial's belt speed and says that lengths and
    speed are taken on the belt; overground it says nothing of a belt."""
    import shutil
    _, session_out = results
    assert main(["report", str(session_out)]) == 0
    assert "belt" not in (session_out / "report.html").read_text(encoding="utf-8")
    copy = tmp_path / "s"
    shutil.copytree(session_out, copy)
    lines = (copy / "metrics.csv").read_text().splitlines()
    subject, session = lines[1].split(",")[:2]
    lines.append(f"{subject},{session},walk01,,,treadmill_belt_speed,1.2514,m/s")
    (copy / "metrics.csv").write_text("\n".join(lines) + "\n")
    assert main(["report", str(copy)]) == 0
    html = (copy / "report.html").read_text(encoding="utf-8")
    assert "On a treadmill (belt speed walk01 1.25 m/s): lengths and speed are taken on the belt." in html


def test_report_rebuilt_from_the_same_results_is_byte_identical(results):
    """No date or random id inside: a lab can diff two reports, or check one against its hash."""
    import hashlib
    _, session_out = results
    digest = lambda: [hashlib.sha256((session_out / f).read_bytes()).hexdigest()  # noqa: E731
                      for f in ("report.html", "report.pdf")]
    assert main(["report", str(session_out)]) == 0
    first = digest()
    assert main(["report", str(session_out)]) == 0
    assert digest() == first


def test_pdf_pages_and_text(results):
    from pypdf import PdfReader
    _, session_out = results
    reader = PdfReader(session_out / "report.pdf")
    assert len(reader.pages) >= 5
    text = "\n".join(p.extract_text() for p in reader.pages)
    for words in ("Gait report", "Data quality", "Spatiotemporal", "walking speed", "Provenance", "hip sagittal"):
        assert words in text, words
    assert EVIL in text           # the PDF shows the id as text (nothing to execute there)


def test_pdf_tables_wrap_long_cells_instead_of_cutting_them():
    """A PDF table's cell longer than its column goes on over further lines of its row: every
    word of every cell is printed, no line is wider than the page's table width, and the other
    columns stay aligned (before stop 27 each cell was cut at 28 characters: the report's
    quality table lost the end of every message)."""
    from gaitlab.report.core import PDF_TABLE_CHARS, _table_lines
    why = ("hip_l: SCoRE over this trial lies 56 mm from the harrington regression, more than the "
           "30 mm allowed (walking fixes a hip poorly along its flexion axis), so the regression is used")
    cols = ["trial", "item", "verdict", "why"]
    cells = [["walk01", "hip_centre_score_rejected", "check", why],
             ["walk02", "tracking_residual_rms_thigh_left_and_more_than_28", "check", "short"]]
    head, body = _table_lines(cols, cells)
    assert len(head) == 1 and head[0].split() == cols
    assert max(len(ln) for ln in head + body) <= PDF_TABLE_CHARS
    starts = [head[0].index(c) for c in cols] + [None]
    rows = []                                   # each row's lines: a row starts with its trial
    for ln in body:
        if ln[:starts[1]].strip():
            rows.append([])
        rows[-1].append(ln)
    assert len(rows) == len(cells)
    for lines, cell in zip(rows, cells):
        for k, text in enumerate(cell):        # each column's slices, read down the row, are the cell
            printed = "".join(ln[starts[k]:starts[k + 1]] for ln in lines)
            assert printed.replace(" ", "") == text.replace(" ", ""), (k, printed)
    assert len(rows[0]) > 1 and len(rows[1]) > 1   # the long cells took more lines
    assert _table_lines([], []) == ([], [])
    assert all(len(ln) <= PDF_TABLE_CHARS for ln in _table_lines(["a"], [["x" * 300]])[1])   # one long word


def test_pdf_table_rows_are_evenly_spaced(tmp_path):
    """A PDF table's rows sit one line step (10.5 pt at 7 pt) apart and what follows the table
    lies below its last row: with one text artist for many rows, matplotlib 3.11 set them 7 pt
    apart from the font's metrics while the page reserved 10.5, so the rows were cramped and a
    gap opened below every table."""
    from pypdf import PdfReader

    from gaitlab.report.core import Report
    rep = Report("spacing")
    rep.add_table("S", ["row", "value"], [[f"r{i:02d}", f"v{i}"] for i in range(30)])
    rep.add_text("S", "after the table")
    path = rep.save_pdf(tmp_path / "r.pdf")
    ys = {}

    def visit(text, cm, tm, font, size):
        t = text.strip()
        if t:
            ys.setdefault(t.split()[0], tm[5] * cm[3] + cm[5])
    PdfReader(path).pages[0].extract_text(visitor_text=visit)
    rows = np.array([ys[f"r{i:02d}"] for i in range(30)])
    steps = -np.diff(rows)
    print("row steps (pt):", np.round(steps[:3], 2), "gap to the text:", round(rows[-1] - ys["after"], 2))
    assert np.allclose(steps, 10.5, atol=0.2)
    assert 10.0 < rows[-1] - ys["after"] < 25.0


def test_centre_methods_legend_names_only_the_methods_present():
    """The legend under the per-trial table of joint-centre methods explains the methods the
    table shows and no others (it once named a rejected SCoRE "56 mm off", the Qualisys walk's
    figure, under every session's table, gait-raw's Davis regression included)."""
    from gaitlab.report.build import _centre_methods_legend
    davis = _centre_methods_legend({"davis_regression"})
    assert davis == "davis_regression = pelvis regression"
    both = _centre_methods_legend({"harrington (SCoRE 56 mm off)", "harrington (SCoRE 59 mm off)", "score"})
    assert both.startswith("score = SCoRE over the trial's own motion; harrington = pelvis regression; ")
    assert "(SCoRE N mm off)" in both and "30 mm allowed" in both and "56" not in both
    assert "acromion" not in both
    assert _centre_methods_legend({"acromion_offset"}) == "acromion_offset = 35 mm below the acromion marker"


@pytest.mark.shared_data
def test_lower_body_report_says_what_its_model_lacks(results, data, tmp_path):
    """gait-raw's report, through the Plug-in-Gait-like lower-body model, shows what that model
    lacks as absent, not as data. The balance table's caption (seed 003's placement norms)
    stands under it only when the table has placement rows: the synthetic session's whole-body
    model has them; gait-raw's has RCOF and margins but no placements, and no caption about
    them. Its ankle has no inversion (the foot takes the shank's y axis), so that panel says so
    instead of plotting rounding at the 1e-15 scale."""
    from pypdf import PdfReader

    from gaitlab.report.build import _identically_zero
    assert _identically_zero({("a", "left"): np.full((2, 101), 1e-15), ("a", "right"): np.zeros((1, 101))}, "a")
    assert not _identically_zero({("a", "left"): np.full((2, 101), 1e-3)}, "a")
    assert not _identically_zero({}, "a")
    _, session_out = results
    assert main(["report", str(session_out)]) == 0
    assert "Placement rows are per leading foot" in (session_out / "report.html").read_text(encoding="utf-8")
    [r] = run(data / "c3d" / "plugin_gait" / "gait-raw.c3d", tmp_path / "out")
    assert main(["report", str(r.out)]) == 0
    html = (r.out / "report.html").read_text(encoding="utf-8")
    assert "peak rcof loading" in html and "placement limit" not in html
    assert "Placement rows are per leading foot" not in html
    text = " ".join(" ".join(p.extract_text().split()) for p in PdfReader(r.out / "report.pdf").pages)
    assert text.count("0 by this body model") == 1                # the ankle's frontal panel only


def test_report_messages_are_whole_or_marked_cut():
    from gaitlab.report.build import MESSAGE_CHARS, _brief
    text = "word " * 50
    assert _brief(text) == text
    long = "word " * 200
    cut = _brief(long)
    assert cut.endswith(" …") and len(cut) <= MESSAGE_CHARS + 2 and long.startswith(cut[:-2])


def test_report_of_a_folder_without_results(tmp_path):
    assert main(["report", str(tmp_path)]) == 2


def test_pdf_fonts_standard_for_latin_pages_embedded_otherwise(tmp_path):
    """A page whose text is all cp1252 names Helvetica/Courier (nothing embedded); a page with
    text beyond it (here a Cyrillic trial name, drawn in a figure) embeds DejaVu, so that the
    name is shown and extractable rather than turned into question marks."""
    from pypdf import PdfReader

    from gaitlab.report import Report
    rep = Report("Gait report — subject Søren, 70 kg ± 0.5, 2 m²")
    rep.add_text("Latin", "Ankle moment (N·m/kg), 5 °")
    rep.add_table("Latin", ["trial", "value"], [["walk01", 1.5]])

    def paint(fig):
        ax = fig.subplots()
        ax.plot([0, 1], [0, 1])
        ax.set_title("проба 1")          # a trial name from the session's files
    rep.add_figure("Other", paint, "a figure whose title comes from a file", height=3.0)
    # the figure shares the first page unless it starts one: it does not fit after a full page
    for i in range(60):
        rep.add_text("Latin", f"line {i}")
    path = rep.save_pdf(tmp_path / "r.pdf")
    reader = PdfReader(path)

    def fonts(page):
        """The fonts the page's content selects (the resource dictionary is the file's, shared
        by every page): base name → embedded?"""
        used = set(re.findall(rb"(/F[\w-]+)\s+[\d.]+\s+Tf", page.get_contents().get_data()))
        out = {}
        for key, ref in page["/Resources"]["/Font"].items():
            if key.encode() in used:
                f = ref.get_object()
                name = str(f["/BaseFont"]).lstrip("/").split("+")[-1]
                out[name] = "/DescendantFonts" in f or "/FontDescriptor" in f
        return out
    pages = [(fonts(p), p.extract_text()) for p in reader.pages]
    latin = [f for f, t in pages if "проба" not in t]
    other = [f for f, t in pages if "проба" in t]
    assert len(other) == 1 and latin
    for f in latin:
        assert f and set(f) <= {"Helvetica", "Helvetica-Bold", "Courier", "Courier-Bold"}, f
        assert not any(f.values()), f                           # named, not embedded
    assert any(name.startswith("DejaVuSans") and emb for name, emb in other[0].items()), other[0]
    text = "\n".join(t for _, t in pages)
    assert "Søren" in text and "±" in text and "N·m/kg" in text and "m²" in text


def test_long_table_text_keeps_its_width_on_a_phone():
    """A table cell of long text (a quality verdict's reason, a trial's error) is marked so that
    on a narrow screen it keeps 16em and the table scrolls sideways, instead of the browser
    squeezing that column to one word a line (seen at 390 px in headless Chromium); short text
    and numbers are left to the table's own layout."""
    from gaitlab.report import Report
    why = "plate contacts left out (two feet, partly off, unsure)"
    rep = Report("t")
    rep.add_table("Data quality", ["trial", "item", "value", "why"], [["walk01", "plate_contacts_flagged", 1.0, why]])
    page = rep.to_html()
    assert f"<td class='long'>{why}</td>" in page
    assert "<td>walk01</td>" in page and "<td>plate_contacts_flagged</td>" in page
    assert re.search(r"@media \(max-width:600px\)\{td\.long\{min-width:16em\}\}", page)


def test_cycles_read_in_either_column_order(results, tmp_path):
    """The report's reader of cycles.csv gives the same curves whether ``percent, value`` come
    last (as the pipeline writes them, split from the right) or not (parsed field by field),
    with quoted fields and a missing value kept as NaN; checked against the csv module."""
    import csv

    import numpy as np

    from gaitlab.report.build import _read_cycles
    _, session_out = results
    with open(session_out / "cycles.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    rows = rows[:303]                                       # three curves
    rows[5]["value"] = ""
    rows[150]["trial"] = 'walk, "odd"'                        # needs quoting
    for r in rows[101:202]:
        r["trial"] = 'walk, "odd"'
    cols = list(rows[0])
    mixed = ["value", "percent"] + [c for c in cols if c not in ("value", "percent")]
    got = []
    for order in (cols, mixed):
        p = tmp_path / f"cycles_{order[0]}.csv"
        with open(p, "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=order)
            w.writeheader()
            w.writerows(rows)
        got.append(_read_cycles(p))
    assert got[0].keys() == got[1].keys() and len(got[0]) == 3
    for key in got[0]:
        np.testing.assert_array_equal(got[0][key], got[1][key])      # NaN where NaN
    for r in rows:
        key = (r["trial"], r["side"], r["cycle"], r["variable"])
        v = got[0][key][int(round(float(r["percent"])))]
        assert (np.isnan(v) and r["value"] == "") or v == float(r["value"])


def test_cycles_reader_names_the_file_and_what_is_wrong(tmp_path):
    """A cycles.csv cut short or holding text where a number belongs is refused with the file,
    the line or the curve, and what is wrong (the command then says the report was not built)."""
    from gaitlab.report.build import _read_cycles
    head = "subject,session,trial,side,cycle,variable,unit,percent,value\n"
    ok = "S,s,walk01,left,1,knee_angle_sagittal,deg,0.0,5.0\n"
    p = tmp_path / "cycles.csv"
    p.write_text(head + ok + "S,s,walk01,left,1,knee_angle_sagittal\n", encoding="utf-8")
    with pytest.raises(ValueError, match=r"cycles\.csv: line 3 has not the header's 9 fields"):
        _read_cycles(p)
    p.write_text(head + ok + "S,s,walk01,left,1,knee_angle_sagittal,deg,1.0,five\n", encoding="utf-8")
    with pytest.raises(ValueError, match=r"cycles\.csv: the curve of trial 'walk01', side 'left', cycle 1, "
                                         r"variable 'knee_angle_sagittal' has a percent or value that is not"):
        _read_cycles(p)


@pytest.mark.shared_data
def test_report_says_how_uncalibrated_joint_centres_were_found(results, data, tmp_path):
    """The synthetic session's centres all come from its functional trials (the calibration
    table lists them), so it has no per-trial table; c3d.org's Qualisys walk, with no
    functional trial, lists its hips as the Harrington regression with how far SCoRE over the
    walk was from it, and its shoulders as SCoRE, in the HTML and the PDF; its record carries a
    warning per rejected hip (which the report's quality table lists)."""
    from pypdf import PdfReader
    caption = "How each trial&#x27;s hip and shoulder centres were found"
    _, session_out = results
    assert main(["report", str(session_out)]) == 0
    assert caption not in (session_out / "report.html").read_text(encoding="utf-8")
    [r] = run(data / "c3d" / "other" / "Qualisys.c3d", tmp_path / "out")
    import json
    [t] = json.loads((r.out / "manifest.json").read_text())["trials"]
    rejected = [p for p in t["problems"] if p["code"] == "hip_centre_score_rejected"]
    assert [p["message"].split(":")[0] for p in rejected] == ["hip_l", "hip_r"]
    assert [p["severity"] for p in rejected] == ["warning", "warning"]
    methods = t["info"]["joint_centres"]["methods"]
    for p in rejected:         # the same distance as the method says
        mm = re.search(r"lies (\d+) mm from", p["message"]).group(1)
        assert methods[p["message"].split(":")[0]] == f"harrington (SCoRE {mm} mm off)"
    assert main(["report", str(r.out)]) == 0
    html = (r.out / "report.html").read_text(encoding="utf-8")
    assert caption in html
    row = re.search(r"<tr><td>Qualisys</td>(.*?)</tr>", html[html.index("hip left"):]).group(1)
    cells = re.findall(r"<td[^>]*>(.*?)</td>", row)
    print(cells)
    assert [c.split(" (")[0] for c in cells] == ["harrington", "harrington", "score", "score"]
    assert all(re.fullmatch(r"harrington \(SCoRE \d+ mm off\)", c) for c in cells[:2])
    text = "\n".join(p.extract_text() for p in PdfReader(r.out / "report.pdf").pages)
    assert "harrington (SCoRE" in text
