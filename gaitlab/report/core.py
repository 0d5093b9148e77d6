"""The Report container: sections of paragraphs, tables and figures → HTML and PDF."""
from __future__ import annotations

import base64
import html
import io
import os
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Report"]

#: the page's style. Tables scroll sideways in their box; on a phone a cell of long text
#: (class "long", over 40 characters) keeps 16em, so that it is not squeezed to a word a line
_CSS = """
body{font-family:-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:0 auto;max-width:1100px;
padding:12px;color:#222;line-height:1.4}
h1{font-size:1.5em;margin:.3em 0}h2{font-size:1.2em;border-bottom:2px solid #ccd;margin-top:1.6em}
nav a{margin-right:.8em;white-space:nowrap}
.tbl{overflow-x:auto}table{border-collapse:collapse;margin:.5em 0;font-size:.9em}
th,td{border:1px solid #ccd;padding:3px 6px;text-align:left;vertical-align:top}th{background:#eef}
td.num{text-align:right;font-variant-numeric:tabular-nums}
.ok{color:#176b2c;font-weight:bold}.check{color:#a15c00;font-weight:bold}.bad{color:#b00020;font-weight:bold}
figure{margin:.6em 0}figure img{max-width:100%;height:auto}figcaption{font-size:.85em;color:#555}
p.note{font-size:.9em;color:#444}
@media (max-width:600px){td.long{min-width:16em}}
@media print{nav{display:none}h2{page-break-before:auto;page-break-after:avoid;break-after:avoid}figure,table{page-break-inside:avoid}}
"""


@dataclass
class _Item:
    kind: str            # "text" | "table" | "figure"
    payload: object
    caption: str = ""


@dataclass
class _Section:
    title: str
    items: list = field(default_factory=list)


def _cell(v) -> tuple[str, bool]:
    if isinstance(v, float):
        if v != v:
            return "–", True
        a = abs(v)
        s = f"{v:.3g}" if (a >= 1e4 or (a < 1e-2 and a != 0)) else f"{v:.3f}".rstrip("0").rstrip(".")
        return s, True
    if isinstance(v, int) and not isinstance(v, bool):
        return str(v), True
    return str(v), False


class Report:
    """A subject report.

    Examples
    --------
    >>> rep = Report("Gait report")                      # doctest: +SKIP
    >>> rep.add_text("Subject", "Mass 70 kg")            # doctest: +SKIP
    >>> rep.add_table("Subject", ["key", "value"], [["id", "S01"]])   # doctest: +SKIP
    >>> rep.add_figure("Kinematics", fig, "Joint angles")            # doctest: +SKIP
    >>> rep.save_html("report.html"); rep.save_pdf("report.pdf")     # doctest: +SKIP
    """

    def __init__(self, title: str):
        self.title = title
        self.sections: list[_Section] = []

    def _section(self, title: str) -> _Section:
        for s in self.sections:
            if s.title == title:
                return s
        s = _Section(title)
        self.sections.append(s)
        return s

    def add_text(self, section: str, text: str, *, verdict: str | None = None) -> None:
        """A paragraph (plain text, escaped on output); ``verdict`` ok/check/bad is shown in colour."""
        self._section(section).items.append(_Item("text", (text, verdict)))

    def add_table(self, section: str, columns: list[str], rows: list[list], caption: str = "") -> None:
        """A table; cells are formatted (floats to 3 decimals/significant digits) and escaped."""
        self._section(section).items.append(_Item("table", (list(columns), [list(r) for r in rows]), caption))

    def add_figure(self, section: str, figure, caption: str = "", *, height: float | None = None) -> None:
        """A figure: a matplotlib ``Figure`` (embedded as SVG in the HTML; a page of its own in
        the PDF, as vectors), or a callable ``paint(fig)`` that draws onto a Figure or SubFigure
        it is given, ``height`` inches tall at A4 width — then the PDF places it on the page
        among the text, and the HTML draws it once at that size."""
        if callable(figure) and height is None:
            raise ValueError("a painting function needs its height (inches)")
        self._section(section).items.append(_Item("figure", (figure, height), caption))

    # ------------------------------------------------------------------ HTML

    def to_html(self) -> str:
        e = html.escape
        parts = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
                 "<meta name='viewport' content='width=device-width, initial-scale=1'>",
                 f"<title>{e(self.title)}</title><style>{_CSS}</style></head><body>",
                 f"<h1>{e(self.title)}</h1><nav>"]
        parts += [f"<a href='#s{i}'>{e(s.title)}</a>" for i, s in enumerate(self.sections)]
        parts.append("</nav>")
        for i, s in enumerate(self.sections):
            parts.append(f"<h2 id='s{i}'>{e(s.title)}</h2>")
            for it in s.items:
                if it.kind == "text":
                    text, verdict = it.payload
                    tag = f"<span class='{verdict}'>{e(verdict)}</span> " if verdict else ""
                    parts.append(f"<p class='note'>{tag}{e(text)}</p>")
                elif it.kind == "table":
                    cols, rows = it.payload
                    parts.append("<div class='tbl'><table><tr>" + "".join(f"<th>{e(str(c))}</th>" for c in cols) + "</tr>")
                    for r in rows:
                        cells = []
                        for v in r:
                            s_, num = _cell(v)
                            cls = (" class='num'" if num else f" class='{s_}'" if s_ in ("ok", "check", "bad")
                                   else " class='long'" if len(s_) > 40 else "")
                            cells.append(f"<td{cls}>{e(s_)}</td>")
                        parts.append("<tr>" + "".join(cells) + "</tr>")
                    parts.append("</table></div>")
                    if it.caption:
                        parts.append(f"<p class='note'>{e(it.caption)}</p>")
                else:
                    figure, height = it.payload
                    data = base64.b64encode(_svg(figure, height)).decode("ascii")
                    parts.append(f"<figure><img alt='{e(it.caption)}' src='data:image/svg+xml;base64,{data}'>"
                                 f"<figcaption>{e(it.caption)}</figcaption></figure>")
        parts.append("</body></html>")
        return "\n".join(parts)

    def save_html(self, path: str | os.PathLike) -> Path:
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(self.to_html(), encoding="utf-8")
        os.replace(tmp, path)
        return path

    # ------------------------------------------------------------------ PDF

    def save_pdf(self, path: str | os.PathLike) -> Path:
        """A4 pages: the title, then per section its text and tables (as text, selectable) and
        its figures (vector), written with matplotlib's PDF backend (fonts: see `_save_page`)."""
        import matplotlib
        from matplotlib.backends.backend_pdf import PdfPages
        from matplotlib.figure import Figure
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        W, H = PAGE_W, PAGE_H
        with matplotlib.rc_context(_RC_PDF), PdfPages(tmp, metadata={"CreationDate": None}) as pdf:
            page = {"fig": None, "y": 0.0}

            def new_page():
                if page["fig"] is not None:
                    _save_page(pdf, page["fig"])
                page["fig"] = Figure(figsize=(W, H))
                page["y"] = 0.95

            def line(text, *, size=8.5, weight=None, family="sans-serif", color="#222"):
                if page["fig"] is None or page["y"] < 0.05:
                    new_page()
                page["fig"].text(0.06, page["y"], _ascii(text), fontsize=size, weight=weight, family=family,
                                 color=color, va="top")
                page["y"] -= (size + 3.5) / 72 / H

            def block(lines, *, size=7, family="monospace", color="#222"):
                """Many lines, one text artist each, at the step :func:`line` uses. (One artist
                for many lines set its line spacing from the font's metrics, which matplotlib
                3.11 reads differently: the lines came out 7 pt apart, not 10.5, and left a gap
                below every table; one artist a line costs no measurable time, median of three
                12-trial reports 2.7 s against 2.5 s, within this machine's noise.)"""
                step = (size + 3.5) / 72 / H
                i = 0
                while i < len(lines):
                    if page["fig"] is None or page["y"] - step < 0.05:
                        new_page()
                    n = max(1, int((page["y"] - 0.05) / step))
                    chunk = lines[i:i + n]
                    for k, ln in enumerate(chunk):
                        page["fig"].text(0.06, page["y"] - k * step, _ascii(ln), fontsize=size, family=family,
                                         color=color, va="top")
                    page["y"] -= step * len(chunk)
                    i += len(chunk)

            new_page()
            line(self.title, size=16, weight="bold")
            for s in self.sections:
                heading = {"due": True}

                def head(s=s, heading=heading):     # written with the section's first text or table
                    if heading["due"]:
                        if page["fig"] is None or page["y"] < 0.15:
                            new_page()
                        page["y"] -= 0.01
                        line(s.title, size=12, weight="bold")
                        heading["due"] = False
                for it in s.items:
                    if it.kind != "figure":
                        head()
                    if it.kind == "text":
                        text, verdict = it.payload
                        for chunk in _wrap((f"[{verdict}] " if verdict else "") + text, 110):
                            line(chunk)
                    elif it.kind == "table":
                        cols, rows = it.payload
                        cells = [[_ascii(_cell(v)[0]) for v in r] for r in rows]      # widths as printed
                        head_lines, body = _table_lines([_ascii(str(c)) for c in cols], cells)
                        for h in head_lines:
                            line(h, family="monospace", size=7, weight="bold")
                        block(body)
                        if it.caption:
                            for chunk in _wrap(it.caption, 120):
                                line(chunk, size=7.5, color="#555")
                        page["y"] -= 6 / 72 / H                  # 6 pt before what follows
                    else:
                        figure, height = it.payload
                        if callable(figure):
                            # on the page among the text: a sub-figure of its height, then the caption
                            cap = _wrap(it.caption, 120)
                            need = (height + 0.15 * len(cap) + 0.1) / H + (0.045 if heading["due"] else 0.0)
                            if page["fig"] is None or page["y"] - need < 0.04:
                                new_page()
                            head()
                            top = 1 - page["y"]
                            gs = page["fig"].add_gridspec(1000, 1, left=0, right=1, top=1, bottom=0, hspace=0)
                            a = int(round(1000 * top))
                            b = min(1000, int(round(1000 * (top + height / H))))
                            figure(page["fig"].add_subfigure(gs[a:b, 0]))
                            page["y"] -= height / H
                            for chunk in cap:
                                line(chunk, size=7.5, color="#555")
                            page["y"] -= 0.006
                            continue
                        if page["fig"] is not None:
                            _save_page(pdf, page["fig"])
                            page["fig"] = None
                        figure.suptitle("\n".join(_wrap(f"{s.title}: {it.caption}", 100)), fontsize=8.5,
                                        x=0.02, ha="left", y=0.995, va="top")
                        _save_page(pdf, figure)
            if page["fig"] is not None:
                _save_page(pdf, page["fig"])
        os.replace(tmp, path)
        return path


PAGE_W, PAGE_H = 8.27, 11.69          # A4, inches

#: matplotlib settings of both renderings: titles at a fixed height above their axes (the
#: automatic placement measures every axis' tick labels again: a tenth of the drawing time)
_RC = {"axes.titley": 1.0}
#: and of the PDF: ASCII minus signs, TrueType fonts where they are embedded (see `_save_page`)
_RC_PDF = {**_RC, "pdf.fonttype": 42, "axes.unicode_minus": False}
#: a page whose text is all in the PDF's standard Latin encoding (WinAnsi, cp1252) is written in
#: the standard fonts every PDF reader has: Helvetica and Courier are named, not embedded.
#: Embedding subsets of DejaVu (four fonts: regular, bold, mono, mono bold) took about a third
#: of the PDF's time, and, from matplotlib 3.11, turning off ligatures on every text another
#: tenth. The standard fonts' metrics come with matplotlib (AFM files), so the layout is exact.
_RC_CORE = {"pdf.use14corefonts": True, "font.sans-serif": ["Helvetica"], "font.monospace": ["Courier"]}
#: the few characters beyond cp1252 that the report's own text uses, written in ASCII on its pages
_ASCII = str.maketrans({"\u2014": "-", "\u2013": "-", "\u2212": "-", "\u2026": "...", "\u2192": "->",
                        "\u2264": "<=", "\u2265": ">=", "\u221a": "sqrt"})


def _svg(figure, height: float | None) -> bytes:
    """A figure as SVG for the HTML: vectors, so that it is sharp on a phone's screen and in
    print, with its text as text (``svg.fonttype: none``: the browser's sans-serif, selectable;
    matplotlib anchors each text by its alignment, so another font's widths do not shift it).
    Drawing it costs less than rasterising it to PNG (no glyph rendering, no compression): about
    a seventh of the HTML's time. Fixed ids and no date keep the bytes the same run to run. The
    HTML embeds it as an image, so that nothing in it (its style sheet, its ids) reaches the page."""
    import matplotlib
    buf = io.BytesIO()
    with matplotlib.rc_context({**_RC, "svg.fonttype": "none", "svg.hashsalt": "gaitlab"}):
        if callable(figure):
            from matplotlib.figure import Figure
            fig = Figure(figsize=(PAGE_W, height))
            figure(fig)
        else:
            fig = figure
        fig.savefig(buf, format="svg", metadata={"Date": None})
    return buf.getvalue()


def _ascii(text: str) -> str:
    return text.translate(_ASCII)


def _save_page(pdf, fig) -> None:
    """One page into the PDF: in the standard fonts when every text on it is in cp1252 (see
    `_RC_CORE`); otherwise (a subject name in Greek or Cyrillic, say) in embedded DejaVu, with
    ligatures turned off where matplotlib shapes text (3.11+, HarfBuzz): a ligature glyph has no
    code point of its own, so the first "fi" made the backend embed a second subset of the font.
    The fonts are chosen when the page is drawn, so the choice is the page's own. The report's
    tick labels are texts of their own (see `build._ticks`), so they are looked at too; a
    colour bar's are matplotlib's, written only while drawing, and are numbers."""
    import logging

    import matplotlib
    from matplotlib.text import Text
    texts = fig.findobj(Text)
    if all(_latin(t.get_text()) for t in texts):
        # the standard fonts' AFM weights are "Medium": matplotlib warns that "normal" is not
        # found, for every text; that is the font it should use, so the warning is dropped here
        log = logging.getLogger("matplotlib.font_manager")
        log.addFilter(_not_weight_warning)
        try:
            with matplotlib.rc_context(_RC_CORE):
                pdf.savefig(fig)
        finally:
            log.removeFilter(_not_weight_warning)
        return
    if hasattr(Text, "set_fontfeatures"):
        for t in texts:
            t.set_fontfeatures(["-liga"])
    pdf.savefig(fig)


def _latin(text: str) -> bool:
    try:
        text.encode("cp1252")
    except UnicodeEncodeError:
        return False
    return True


def _not_weight_warning(record) -> bool:
    """A logging filter: drops matplotlib's "Failed to find font weight" (for the standard fonts)."""
    return not str(record.msg).startswith("findfont: Failed to find font weight")


#: characters of a PDF table line (7 pt monospace across the A4 page's text width), and the
#: widest a column is made before the others have their natural width
PDF_TABLE_CHARS, PDF_COLUMN_CHARS = 120, 28


def _table_lines(cols: list[str], cells: list[list[str]], *, chars: int = PDF_TABLE_CHARS,
                 column: int = PDF_COLUMN_CHARS) -> tuple[list[str], list[str]]:
    """A table as monospace text lines (header lines, body lines) no wider than ``chars``: each
    column as wide as its widest cell up to ``column`` characters, the room left over given to
    the columns that want more, the last first (a table's last column is usually its
    explanation); a cell longer than its column wraps onto further lines of its row, so nothing
    is cut off."""
    import textwrap
    n = len(cols)
    if not n:
        return [], []
    natural = [max([len(cols[k])] + [len(r[k]) for r in cells if k < len(r)]) for k in range(n)]
    width = [max(1, min(column, w)) for w in natural]
    spare = chars - sum(width) - 2 * (n - 1)
    for k in reversed(range(n)):
        more = min(max(spare, 0), natural[k] - width[k])
        width[k] += more
        spare -= more

    def rows_of(vals):
        parts = [textwrap.wrap(str(v), w, break_long_words=True, break_on_hyphens=False) or [""]
                 for v, w in zip(vals, width)]
        return ["  ".join((p[i] if i < len(p) else "").ljust(w) for p, w in zip(parts, width)).rstrip()
                for i in range(max(len(p) for p in parts))]
    return rows_of(cols), [ln for r in cells for ln in rows_of(list(r) + [""] * (n - len(r)))]


def _wrap(text: str, width: int) -> list[str]:
    import textwrap
    return textwrap.wrap(text, width) or [""]
