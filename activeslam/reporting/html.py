r"""``report.html``: the sweep report as one page (figures embedded, tables sortable).

The page is rendered from the same Markdown lines as ``report.md`` (one source, two views), by a
converter for the subset the report writes: ``#``-headings, paragraphs, ``- `` lists, pipe
tables (``\|`` escapes a pipe in a cell), images on a line of their own (``![alt](path)``,
embedded as base64 ``data:`` URIs, so the file can be mailed or archived alone) and inline
```code```, ``**bold**`` and ``*italic*``. Every table is sortable: a click on a column heading
sorts its rows by that column (numbers by value, taking the first number of a cell such as
``0.12 [0.1, 0.14] (n=5)``; text by name), a second click reverses the order. Nothing is
loaded from outside the page.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

STYLE = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 2em auto; max-width: 1200px;
       padding: 0 1em; color: #222; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; margin-top: 2em; }
code { background: #f3f3f3; padding: 0 0.2em; border-radius: 3px; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 13px; display: block;
        overflow-x: auto; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left;
         white-space: nowrap; }
th { background: #eef2f7; cursor: pointer; user-select: none; position: sticky; top: 0; }
th[aria-sort="ascending"]::after { content: " \\25B2"; }
th[aria-sort="descending"]::after { content: " \\25BC"; }
tr:nth-child(even) td { background: #fafafa; }
img { max-width: 100%; border: 1px solid #eee; }
"""

SCRIPT = """
function cellKey(text) {
  const number = /^\\s*([-+]?(\\d+\\.?\\d*|\\.\\d+)(e[-+]?\\d+)?|[-+]?inf)/i;
  const m = text.replace(/,/g, " ").match(number);
  if (!m) return [1, text.trim().toLowerCase()];
  const v = m[1].toLowerCase();
  return [0, v.endsWith("inf") ? (v.startsWith("-") ? -Infinity : Infinity) : parseFloat(v)];
}
function sortBy(table, col, th) {
  const body = table.tBodies[0];
  const asc = th.getAttribute("aria-sort") !== "ascending";
  for (const other of table.tHead.rows[0].cells) other.removeAttribute("aria-sort");
  th.setAttribute("aria-sort", asc ? "ascending" : "descending");
  const rows = Array.from(body.rows);
  rows.sort((a, b) => {
    const x = cellKey(a.cells[col].textContent), y = cellKey(b.cells[col].textContent);
    const c = x[0] - y[0] || (x[1] < y[1] ? -1 : x[1] > y[1] ? 1 : 0);
    return asc ? c : -c;
  });
  for (const row of rows) body.appendChild(row);
}
document.querySelectorAll("table.sortable").forEach((table) => {
  Array.from(table.tHead.rows[0].cells).forEach((th, col) => {
    th.title = "sort by this column";
    th.addEventListener("click", () => sortBy(table, col, th));
  });
  table.dataset.sortable = "ready";
});
"""

_IMAGE = re.compile(r"^!\[(?P<alt>[^\]]*)\]\((?P<src>[^)]+)\)$")


def _inline(text: str) -> str:
    """Escaped HTML of one line with ``code``, **bold** and *italic*."""
    out = []
    for i, part in enumerate(re.split(r"`([^`]*)`", text)):
        if i % 2:
            out.append(f"<code>{html.escape(part)}</code>")
            continue
        part = html.escape(part)
        part = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", part)
        part = re.sub(r"(?<![\w*])\*(?!\s)(.+?)(?<!\s)\*(?![\w*])", r"<em>\1</em>", part)
        out.append(part)
    return "".join(out)


def _cells(line: str) -> list[str]:
    r"""The cells of a pipe-table line (``\|`` is a pipe inside a cell)."""
    body = line.strip()
    body = body[1:] if body.startswith("|") else body
    body = body[:-1] if body.endswith("|") and not body.endswith("\\|") else body
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", body)]


def _image(alt: str, src: str, base: Path) -> str:
    path = base / src
    try:
        data = base64.b64encode(path.read_bytes()).decode("ascii")
    except OSError:
        return f"<p><em>figure {html.escape(src)} is missing</em></p>"
    mime = "image/png" if path.suffix.lower() == ".png" else "image/" + path.suffix.lstrip(".")
    return (
        f'<figure><img alt="{html.escape(alt)}" src="data:{mime};base64,{data}">'
        f"<figcaption>{html.escape(alt)}</figcaption></figure>"
    )


def markdown_to_html(markdown: str, base: Path, title: str) -> str:
    """The page of ``markdown`` (the report's subset), images read relative to ``base``."""
    lines = markdown.splitlines()
    body: list[str] = []
    paragraph: list[str] = []

    def flush() -> None:
        if paragraph:
            body.append("<p>" + " ".join(_inline(p) for p in paragraph) + "</p>")
            paragraph.clear()

    i = 0
    while i < len(lines):
        line = lines[i].rstrip()
        if not line.strip():
            flush()
            i += 1
            continue
        heading = re.match(r"^(#{1,6}) (.*)$", line)
        image = _IMAGE.match(line.strip())
        if heading:
            flush()
            level = len(heading.group(1))
            body.append(f"<h{level}>{_inline(heading.group(2))}</h{level}>")
        elif image:
            flush()
            body.append(_image(image["alt"], image["src"], base))
        elif line.startswith("|") and i + 1 < len(lines) and lines[i + 1].startswith("|---"):
            flush()
            head = _cells(line)
            rows = []
            i += 2
            while i < len(lines) and lines[i].startswith("|"):
                rows.append(_cells(lines[i]))
                i += 1
            body.append('<table class="sortable"><thead><tr>')
            body.append("".join(f"<th>{_inline(h)}</th>" for h in head) + "</tr></thead><tbody>")
            for row in rows:
                body.append("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in row) + "</tr>")
            body.append("</tbody></table>")
            continue
        elif line.startswith("- "):
            flush()
            items = []
            while i < len(lines) and lines[i].startswith("- "):
                items.append(f"<li>{_inline(lines[i][2:])}</li>")
                i += 1
            body.append("<ul>" + "".join(items) + "</ul>")
            continue
        else:
            paragraph.append(line.strip())
        i += 1
    flush()
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>\n"
        + "\n".join(body)
        + f"\n<script>{SCRIPT}</script>\n</body></html>\n"
    )
