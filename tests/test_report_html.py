"""``report.html``: the report's Markdown as one offline HTML file with its figures embedded."""

from __future__ import annotations

import base64
import io
import re

from PIL import Image

from forestnav.reproduce.html import markdown_to_html, report_html, write_report_html
from forestnav.reproduce.runner import reproduce


def _png(color: tuple[int, int, int]) -> bytes:
    buf = io.BytesIO()
    Image.new("RGB", (4, 3), color).save(buf, format="PNG")
    return buf.getvalue()


def test_blocks_and_inline():
    md = "\n".join(
        [
            "# forestnav: *The Improved A\\* Algorithm*",
            "",
            "Run: `x < y` and **bold** text,",
            "on two lines; a_b_c and 2 * 3 * 4 stay.",
            "",
            "- nodes: ours 29.48%, **not reproduced**.",
            "- time: see [the CSV](table2.csv)",
            "",
            "| size | stage |",
            "|---|---|",
            "| 20 | opt1+2 |",
            "| 30 | a \\| b |",
        ]
    )
    assert markdown_to_html(md).splitlines() == [
        "<h1>forestnav: <em>The Improved A* Algorithm</em></h1>",
        "<p>Run: <code>x &lt; y</code> and <strong>bold</strong> text, "
        "on two lines; a_b_c and 2 * 3 * 4 stay.</p>",
        "<ul>",
        "<li>nodes: ours 29.48%, <strong>not reproduced</strong>.</li>",
        '<li>time: see <a href="table2.csv">the CSV</a></li>',
        "</ul>",
        "<table>",
        "<thead><tr><th>size</th><th>stage</th></tr></thead>",
        "<tbody>",
        "<tr><td>20</td><td>opt1+2</td></tr>",
        "<tr><td>30</td><td>a | b</td></tr>",
        "</tbody>",
        "</table>",
    ]


def test_html_in_the_text_is_escaped():
    out = markdown_to_html('A <script>alert("x")</script> & more')
    assert out == '<p>A &lt;script&gt;alert("x")&lt;/script&gt; &amp; more</p>'


def test_figures_are_embedded_and_nothing_is_fetched(tmp_path):
    red, blue = _png((255, 0, 0)), _png((0, 0, 255))
    (tmp_path / "a.png").write_bytes(red)
    (tmp_path / "b.png").write_bytes(blue)
    md = "# R\n\n## Figures\n\n![a.png](a.png)\n![b.png](b.png)\n![gone.png](gone.png)\n"
    page = report_html(md, tmp_path)
    sources = re.findall(r'src="([^"]*)"', page)
    assert [base64.b64decode(s.split(",", 1)[1]) for s in sources] == [red, blue]
    assert all(s.startswith("data:image/png;base64,") for s in sources)
    assert "figure not found: gone.png" in page
    assert "<title>R</title>" in page
    assert not re.search(r"https?://|<link|<script", page)


def test_reproduce_writes_report_html(tmp_path):
    reproduce("table2", tmp_path, quick=True, repeats=1, progress=False, log=lambda m: None)
    page = (tmp_path / "report.html").read_text()
    figures = sorted(p.name for p in tmp_path.glob("*.png"))
    assert figures and page.count('<img src="data:image/png;base64,') == len(figures)
    assert "<table>" in page and "Table 2" in page
    assert write_report_html(tmp_path).read_text() == page  # from report.md: the same page
