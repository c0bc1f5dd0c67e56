"""A small document model written out as Markdown and as self-contained HTML.

The reproduce report is a list of blocks (headings, paragraphs, tables, figures);
both renderings come from the same blocks, and the HTML embeds the figures as base64
PNG so that it can be mailed or archived as one file.
"""
from __future__ import annotations

import base64
import html
import os
from dataclasses import dataclass, field
from pathlib import Path

from ..files import atomic_write

__all__ = ["Document"]


def _cell(text: str) -> str:
    """A Markdown table cell: its pipes escaped (``max |Ks|`` would end the cell) and
    its line breaks turned into spaces."""
    return str(text).replace("|", "\\|").replace("\n", " ")


@dataclass
class Document:
    title: str
    blocks: list = field(default_factory=list)

    def heading(self, text: str, level: int = 2):
        self.blocks.append(("h", level, text))

    def para(self, text: str):
        self.blocks.append(("p", text))

    def bullets(self, items: list[str]):
        self.blocks.append(("ul", list(items)))

    def table(self, header: list[str], rows: list[list]):
        self.blocks.append(("table", header, [[str(c) for c in r] for r in rows]))

    def figure(self, path: str | Path, caption: str):
        self.blocks.append(("fig", Path(path), caption))

    # ------------------------------------------------------------ output
    def markdown(self, base: Path) -> str:
        out = [f"# {self.title}", ""]
        for b in self.blocks:
            if b[0] == "h":
                out += ["#" * b[1] + " " + b[2], ""]
            elif b[0] == "p":
                out += [b[1], ""]
            elif b[0] == "ul":
                out += [f"- {item}" for item in b[1]] + [""]
            elif b[0] == "table":
                out.append("| " + " | ".join(map(_cell, b[1])) + " |")
                out.append("|" + "---|" * len(b[1]))
                out += ["| " + " | ".join(map(_cell, r)) + " |" for r in b[2]]
                out.append("")
            elif b[0] == "fig":
                rel = os.path.relpath(b[1], base)
                out += [f"![{b[2]}]({rel})", "", f"*{b[2]}*", ""]
        return "\n".join(out)

    def html(self) -> str:
        esc = html.escape
        out = ["<!DOCTYPE html><html><head><meta charset='utf-8'>",
               f"<title>{esc(self.title)}</title><style>",
               "body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.45}",
               "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:.2em .5em}",
               "figure{margin:1.5em 0}img{max-width:100%}figcaption{font-size:.92em;color:#333}",
               "</style></head><body>", f"<h1>{esc(self.title)}</h1>"]
        for b in self.blocks:
            if b[0] == "h":
                out.append(f"<h{b[1]}>{esc(b[2])}</h{b[1]}>")
            elif b[0] == "p":
                out.append(f"<p>{esc(b[1])}</p>")
            elif b[0] == "ul":
                out.append("<ul>" + "".join(f"<li>{esc(i)}</li>" for i in b[1]) + "</ul>")
            elif b[0] == "table":
                head = "".join(f"<th>{esc(h)}</th>" for h in b[1])
                rows = "".join("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>"
                               for r in b[2])
                out.append(f"<table><tr>{head}</tr>{rows}</table>")
            elif b[0] == "fig":
                data = base64.b64encode(Path(b[1]).read_bytes()).decode()
                out.append(f"<figure><img src='data:image/png;base64,{data}' "
                           f"alt='{esc(b[2])}'><figcaption>{esc(b[2])}</figcaption></figure>")
        out.append("</body></html>")
        return "\n".join(out)

    def write(self, directory: Path, stem: str = "report") -> tuple[Path, Path]:
        directory = Path(directory)
        md = directory / f"{stem}.md"
        ht = directory / f"{stem}.html"
        atomic_write(md, self.markdown(directory))
        atomic_write(ht, self.html())
        return md, ht
