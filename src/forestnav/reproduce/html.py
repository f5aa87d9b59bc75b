"""``report.html``: the reproduction report as one HTML file that reads offline.

The report is written as Markdown (``report.md``); :func:`markdown_to_html`
converts the subset it uses (headings, paragraphs, pipe tables, bullet lists,
bold, italics, inline code, links, figures) and :func:`report_html` embeds every
figure as a ``data:`` URI, so the file needs neither the folder beside it nor
a network. Nothing is fetched: no fonts, scripts or style sheets from outside.
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Callable
from pathlib import Path

from forestnav.fileio import atomic_write

__all__ = ["markdown_to_html", "report_html", "write_report_html"]

_MEDIA = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".svg": "image/svg+xml"}
_STYLE = """
body { font: 15px/1.5 system-ui, sans-serif; color: #1d2521; max-width: 1100px; margin: 2em auto;
  padding: 0 1em; }
h1, h2, h3 { color: #24412f; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 13px; }
th, td { border: 1px solid #cfd6d1; padding: 3px 7px; text-align: right; }
th { background: #eef2ef; }
td:first-child, th:first-child { text-align: left; }
code { background: #f1f3f1; padding: 0 3px; }
figure { margin: 1em 0; }
figure img { max-width: 100%; border: 1px solid #dde3de; }
figcaption { color: #5b6a61; font-size: 13px; }
"""


def _inline(text: str, image: Callable[[str, str], str]) -> str:
    """Inline Markdown of one block's text to HTML (the text is escaped first)."""
    keep: list[str] = []

    def hold(s: str) -> str:
        keep.append(s)
        return f"\x00{len(keep) - 1}\x00"

    text = re.sub(r"`([^`]+)`", lambda m: hold(f"<code>{html.escape(m.group(1))}</code>"), text)
    text = re.sub(r"\\([\\`*_{}\[\]()#+\-.!|])", lambda m: hold(html.escape(m.group(1))), text)
    figure = r"!\[([^\]]*)\]\(([^)\s]+)\)"
    text = re.sub(figure, lambda m: hold(image(m.group(1), m.group(2))), text)
    text = html.escape(text, quote=False)
    text = re.sub(
        r"\[([^\]]+)\]\(([^)\s]+)\)",
        lambda m: f'<a href="{html.escape(m.group(2))}">{m.group(1)}</a>',
        text,
    )
    text = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", text)
    text = re.sub(r"(?<![\w*])\*(?!\s)(.+?)(?<!\s)\*(?![\w*])", r"<em>\1</em>", text)
    return re.sub(r"\x00(\d+)\x00", lambda m: keep[int(m.group(1))], text)


def _cells(line: str) -> list[str]:
    line = line.strip()
    line = line[1:] if line.startswith("|") else line
    line = line[:-1] if line.endswith("|") and not line.endswith("\\|") else line
    return [c.strip() for c in re.split(r"(?<!\\)\|", line)]


def markdown_to_html(text: str, image: Callable[[str, str], str] | None = None) -> str:
    """The HTML body of the Markdown subset of the reports.

    ``image(alt, src)`` returns the HTML of a figure (default: an ``<img>``
    pointing at ``src``).

    Examples
    --------
    >>> md = "# T\\n\\nSome *x* and **y**.\\n\\n| a | b |\\n|---|---|\\n| 1 | 2 |"
    >>> print(markdown_to_html(md))
    <h1>T</h1>
    <p>Some <em>x</em> and <strong>y</strong>.</p>
    <table>
    <thead><tr><th>a</th><th>b</th></tr></thead>
    <tbody>
    <tr><td>1</td><td>2</td></tr>
    </tbody>
    </table>
    """

    def plain_image(alt: str, src: str) -> str:
        return f'<img src="{html.escape(src)}" alt="{html.escape(alt)}">'

    img = image or plain_image
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if not stripped:
            i += 1
            continue
        if stripped.startswith("```"):
            j = i + 1
            while j < len(lines) and not lines[j].strip().startswith("```"):
                j += 1
            out.append(f"<pre><code>{html.escape(chr(10).join(lines[i + 1 : j]))}</code></pre>")
            i = j + 1
            continue
        heading = re.match(r"(#{1,6})\s+(.*)", stripped)
        if heading:
            n = len(heading.group(1))
            out.append(f"<h{n}>{_inline(heading.group(2), img)}</h{n}>")
            i += 1
            continue
        if stripped.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].strip().startswith("|"):
                rows.append(_cells(lines[i]))
                i += 1
            body = rows[2:] if len(rows) > 1 and all(set(c) <= set(":- ") for c in rows[1]) else []
            head = rows[0] if body or len(rows) > 1 else []
            if not head:
                body = rows
            out.append("<table>")
            if head:
                cells = "".join(f"<th>{_inline(c, img)}</th>" for c in head)
                out.append(f"<thead><tr>{cells}</tr></thead>")
            out.append("<tbody>")
            for r in body:
                out.append("<tr>" + "".join(f"<td>{_inline(c, img)}</td>" for c in r) + "</tr>")
            out += ["</tbody>", "</table>"]
            continue
        if re.match(r"[-*]\s+", stripped):
            items: list[str] = []
            while i < len(lines) and lines[i].strip():
                s = lines[i].strip()
                if re.match(r"[-*]\s+", s):
                    items.append(s[2:].strip())
                elif items:
                    items[-1] += " " + s
                i += 1
            out.append("<ul>")
            out += [f"<li>{_inline(t, img)}</li>" for t in items]
            out.append("</ul>")
            continue
        para = [stripped]
        i += 1
        while i < len(lines) and lines[i].strip():
            s = lines[i].strip()
            if s.startswith(("#", "|", "```")) or re.match(r"[-*]\s+", s):
                break
            para.append(s)
            i += 1
        joined = " ".join(para)
        if re.fullmatch(r"(!\[[^\]]*\]\([^)\s]+\)\s*)+", joined):
            out.append(_inline(joined, img))
        else:
            out.append(f"<p>{_inline(joined, img)}</p>")
    return "\n".join(out)


def report_html(markdown: str, folder: str | Path, title: str = "forestnav report") -> str:
    """A self-contained HTML page of ``markdown``; figures are read from ``folder`` and embedded.

    A figure that is missing or not an image file is shown as its name, not
    as a link. Links to other files stay links.
    """
    base = Path(folder)

    def embedded(alt: str, src: str) -> str:
        p = base / src
        media = _MEDIA.get(p.suffix.lower())
        caption = f"<figcaption>{html.escape(alt or src)}</figcaption>"
        if media is None or not p.is_file() or "://" in src:
            return f"<figure><em>figure not found: {html.escape(src)}</em>{caption}</figure>"
        data = base64.b64encode(p.read_bytes()).decode("ascii")
        return (
            f'<figure><img src="data:{media};base64,{data}" alt="{html.escape(alt)}">'
            f"{caption}</figure>"
        )

    body = markdown_to_html(markdown, embedded)
    heading = re.search(r"<h1>(.*?)</h1>", body)
    name = re.sub(r"<[^>]+>", "", heading.group(1)) if heading else title
    return (
        '<!doctype html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{name}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n{body}\n</body>\n</html>\n"
    )


def write_report_html(folder: str | Path, markdown: str | None = None) -> Path:
    """Write ``folder/report.html`` from ``markdown`` (default: ``folder/report.md``); atomic."""
    base = Path(folder)
    text = (base / "report.md").read_text(encoding="utf-8") if markdown is None else markdown
    target = base / "report.html"
    with atomic_write(target, "w") as fh:
        fh.write(report_html(text, base))
    return target
