"""The render stage of a report: content blocks to Markdown and to one self-contained HTML page.

A block is ``(kind, value)``:

* ``("h1" | "h2", text)``; ``("p", text)`` (``**bold**`` marks); ``("ul", [text, ...])``;
* ``("verdict", [text, ...])``: the short verdict at the top (a highlighted box in HTML);
* ``("table", frame)``: a pandas DataFrame (its index is shown when named); column names carry units;
* ``("img", file)`` or ``("figure", (file, caption))``: an image by a path relative to the report.

HTML tables scroll inside a box with their header row sticky; numbers are right-aligned; images are
referenced by relative paths only.
"""

from __future__ import annotations

import html
import re
from typing import Any

import pandas as pd

STYLE = """
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;max-width:1180px;margin:24px auto;padding:0 16px;
color:#1d2430;line-height:1.45}
h1{font-size:1.6em;margin-bottom:.2em}h2{font-size:1.2em;margin-top:1.8em;border-bottom:1px solid #dde2ea;
padding-bottom:.2em}
.verdict{background:#f3f7ff;border-left:5px solid #3b6fd8;padding:10px 16px;margin:14px 0;border-radius:4px}
.verdict ul{margin:.3em 0;padding-left:1.2em}
.table{max-height:460px;overflow:auto;border:1px solid #dde2ea;border-radius:4px;margin:8px 0 14px}
table{border-collapse:separate;border-spacing:0;font-size:13px;width:100%}
th,td{padding:4px 10px;border-bottom:1px solid #eef1f5;text-align:right;white-space:nowrap}
th:first-child,td:first-child{text-align:left}
thead th{position:sticky;top:0;background:#f7f8fa;border-bottom:2px solid #c9d1dd;z-index:1;white-space:normal;
vertical-align:bottom}
tbody th{text-align:left;font-weight:500}
tbody tr:hover{background:#fafbfd}
figure{margin:10px 0 18px}figure img{max-width:100%;border:1px solid #eef1f5}
figcaption{font-size:13px;color:#546070}
"""


def markdown_table(frame: pd.DataFrame, index: bool = True) -> str:
    """A GitHub-flavoured Markdown table of ``frame`` (with its index as the first column when ``index``)."""
    frame = frame.reset_index() if index else frame
    header = "| " + " | ".join(str(c) for c in frame.columns) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    body = ["| " + " | ".join(str(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([header, rule, *body])


def _bold_html(text: str) -> str:
    return re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", html.escape(text))


def _html_table(frame: pd.DataFrame) -> str:
    named = frame.index.name is not None
    head = ([html.escape(str(frame.index.name))] if named else []) + [html.escape(str(c)) for c in frame.columns]
    rows = []
    for key, row in zip(frame.index, frame.itertuples(index=False), strict=True):
        cells = ([f"<th>{html.escape(str(key))}</th>"] if named else []) + [
            f"<td>{html.escape(str(v))}</td>" for v in row
        ]
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return (
        '<div class="table"><table><thead><tr>'
        + "".join(f"<th>{h}</th>" for h in head)
        + "</tr></thead><tbody>"
        + "".join(rows)
        + "</tbody></table></div>"
    )


def render(blocks: list[tuple[str, Any]], title: str = "impedance-gym eval") -> tuple[str, str]:
    """(Markdown, HTML) of ``blocks`` (see the module docstring).

    Raises:
        ValueError: an unknown block kind.
    """
    md, body = [], []
    for kind, value in blocks:
        if kind in ("h1", "h2"):
            md.append(("# " if kind == "h1" else "## ") + value)
            body.append(f"<{kind}>{html.escape(value)}</{kind}>")
        elif kind == "p":
            md.append(value)
            body.append(f"<p>{_bold_html(value)}</p>")
        elif kind == "ul":
            md.append("\n".join(f"- {item}" for item in value))
            body.append("<ul>" + "".join(f"<li>{_bold_html(item)}</li>" for item in value) + "</ul>")
        elif kind == "verdict":
            md.append("\n".join(f"> {item}" for item in value))
            items = "".join(f"<li>{_bold_html(item)}</li>" for item in value)
            body.append(f'<div class="verdict"><b>Verdict</b><ul>{items}</ul></div>')
        elif kind == "table":
            md.append(markdown_table(value, index=value.index.name is not None))
            body.append(_html_table(value))
        elif kind in ("img", "figure"):
            file, caption = (value, "") if kind == "img" else value
            md.append(f"![{caption or file}]({file})" + (f"\n\n*{caption}*" if caption else ""))
            cap = f"<figcaption>{_bold_html(caption)}</figcaption>" if caption else ""
            body.append(f'<figure><img src="{html.escape(file)}" alt="{html.escape(caption or file)}">{cap}</figure>')
        else:
            raise ValueError(f"unknown report block kind {kind!r}")
    page = (
        f"<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        f"<meta name='viewport' content='width=device-width, initial-scale=1'><title>{html.escape(title)}</title>"
        f"<style>{STYLE}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )
    return "\n\n".join(md) + "\n", page
