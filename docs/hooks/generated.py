"""MkDocs hook: the pages generated at build time, so that each has one source.

* ``model/*.md``: docs/model.md (the single-file document, which stays the source) split
  at its sections 1-9, one page each, with an index page of its introduction;
* ``cli.md``: ``casshell <command> --help`` for every command of
  :data:`casshell.app.commands.COMMANDS`, from the parsers the command line builds.

``mkdocs.yml`` lists this file under ``hooks:``; MkDocs calls :func:`on_files` before it
builds the navigation, so the nav may name the generated pages.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

from mkdocs.structure.files import File

DOCS = Path(__file__).resolve().parents[1]
#: the width argparse wraps the help at (it reads $COLUMNS): the same page on every machine
HELP_WIDTH = "88"


#: a display formula on its own line inside a paragraph or list item (GitHub shows it as
#: display maths; pymdownx.arithmatex takes $$ blocks only between blank lines)
INLINE_DISPLAY = re.compile(r"(?<=[^\n]\n)([ \t]*)\$\$([^$\n]+)\$\$[ \t]*$", re.M)


def display_inline(text: str) -> str:
    """Display formulas inside paragraphs as inline ``\\displaystyle`` maths."""
    return INLINE_DISPLAY.sub(r"\1$\\displaystyle \2$", text)


def model_pages(text: str) -> list[tuple[str, str, str]]:
    """docs/model.md split at its level-2 headings ``## N. Title``: (file, title, Markdown)
    for the introduction (``model/index.md``) and each section, headings raised a level."""
    parts = re.split(r"^(?=## )", display_inline(text), flags=re.M)
    intro, sections = parts[0], parts[1:]
    pages, listing = [], []
    for part in sections:
        heading, _, body = part.partition("\n")
        title = heading[3:].strip()
        number = title.split(".", 1)[0].strip()
        words = re.findall(r"[a-z0-9]+", title.split(".", 1)[1].lower())
        slug = "-".join(words[:3])
        name = f"model/{number}-{slug}.md".replace(" ", "")
        body = re.sub(r"^#(#+ )", r"\1", body, flags=re.M)   # ### -> ##, #### -> ###
        pages.append((name, title, f"# {title}\n{body}"))
        listing.append(f"- [{title}]({Path(name).name})")
    intro_body = re.sub(r"^# .*\n", "", intro, count=1)
    index = ("# The model and its conventions\n" + intro_body.rstrip() + "\n\n"
             "## Sections\n\n" + "\n".join(listing) + "\n\n"
             "The same text as one file: `docs/model.md` in the repository.\n")
    return [("model/index.md", "The model and its conventions", index)] + pages


def cli_page() -> str:
    """The command line reference: every command's ``--help`` as the parser prints it."""
    from casshell.app.cli import build_parser
    from casshell.app.commands import COMMANDS

    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = HELP_WIDTH
    try:
        parser = build_parser(full=True)
        sub = next(a for a in parser._actions if a.dest == "command")
        out = ["# Command line reference", "",
               "Generated from the command line's own parsers (`casshell/app/cli.py`, one "
               "module per command in `casshell/app/commands/`) when the site is built: "
               "each section is what `casshell COMMAND --help` prints.", "",
               "## casshell", "", "```text", parser.format_help().rstrip(), "```", ""]
        for name, help_text in COMMANDS:
            out += [f"## casshell {name}", "", help_text[0].upper() + help_text[1:] + ".", "",
                    "```text", sub.choices[name].format_help().rstrip(), "```", ""]
    finally:
        if old is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old
    return "\n".join(out)


def generated_pages() -> dict[str, str]:
    """Every generated page: its path under docs/ and its Markdown."""
    pages = {name: text for name, _, text in model_pages((DOCS / "model.md").read_text())}
    pages["cli.md"] = cli_page()
    return pages


#: a Sphinx role in a docstring as mkdocstrings leaves it (``:class:`~casshell.x.Y` ``)
SPHINX_ROLE = re.compile(r":(?:class|func|meth|attr|mod|data|exc|obj):<code>(~?)([\w.]+)</code>")


def plain_roles(html: str) -> str:
    """The docstrings' Sphinx roles as plain code (``~`` keeps the last name only)."""
    return SPHINX_ROLE.sub(lambda m: "<code>" + (m.group(2).rsplit(".", 1)[-1] if m.group(1)
                                                   else m.group(2)) + "</code>", html)


def on_page_content(html, page, config, files):
    return plain_roles(html)


def on_files(files, config):
    for name, text in generated_pages().items():
        files.append(File.generated(config, name, content=text))
    return files
