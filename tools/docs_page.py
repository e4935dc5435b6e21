"""Write a measuring tool's tables into a docs page, between markers, so that no figure is typed by hand.

A block is the text between ``<!-- BEGIN <tool> <name> -->`` and ``<!-- END <tool> <name> -->``
on lines of their own. ``replace_block`` swaps the block's text for the new one, or appends the
block (with its markers) at the end of the page when it is missing, and creates the page when
there is none. The prose around the blocks is the page's own and is never touched.

A tool adds the options with ``add_options`` and, once it has printed its tables inside
``capture()``, calls ``publish``: with ``--write-docs`` the block goes into the tool's default
page, with ``--page PATH`` into that page.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import re
import shlex
import sys
from collections.abc import Iterator
from pathlib import Path

DOCS = Path(__file__).resolve().parent.parent / "docs"


def _markers(tool: str, name: str) -> tuple[str, str]:
    """The begin and end marker lines of the block ``name`` written by ``tool``."""
    return f"<!-- BEGIN {tool} {name} -->", f"<!-- END {tool} {name} -->"


def replace_block(page: Path, tool: str, name: str, body: str) -> None:
    """Put ``body`` between the markers of block ``name`` of ``tool`` in ``page``.

    The page and its folder are created if missing; a missing block is appended at the end.
    Raises ``ValueError`` if the page holds a begin marker without its end marker (a page
    edited by hand into a state that would lose text).
    """
    begin, end = _markers(tool, name)
    block = f"{begin}\n{body.strip()}\n{end}"
    text = page.read_text(encoding="utf-8") if page.exists() else ""
    pattern = re.compile(rf"^{re.escape(begin)}$.*?^{re.escape(end)}$", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(lambda _: block, text, count=1)
    elif begin in text:
        raise ValueError(f"{page}: {begin!r} has no {end!r}")
    else:
        text = (text.rstrip() + "\n\n" if text.strip() else "") + block + "\n"
    page.parent.mkdir(parents=True, exist_ok=True)
    page.write_text(text, encoding="utf-8")


def add_options(parser: argparse.ArgumentParser, default_page: str) -> None:
    """Add ``--write-docs`` (into ``docs/<default_page>``) and ``--page PATH`` to a tool's parser."""
    parser.add_argument(
        "--write-docs",
        action="store_true",
        help=f"also write the tables into docs/{default_page}, between this run's markers",
    )
    parser.add_argument("--page", type=Path, help="also write the tables into this page, between this run's markers")
    parser.set_defaults(default_page=DOCS / default_page)


@contextlib.contextmanager
def capture() -> Iterator[io.StringIO]:
    """Copy what is printed to stdout meanwhile into the yielded buffer (it is still printed)."""
    buffer = io.StringIO()
    out = sys.stdout

    class Tee(io.TextIOBase):
        def write(self, s: str) -> int:
            buffer.write(s)
            return out.write(s)

        def flush(self) -> None:
            out.flush()

    with contextlib.redirect_stdout(Tee()):
        yield buffer


def command_line(tool: str) -> str:
    """The command that reproduces this run, as a reader would type it (the docs options left out)."""
    args, skip = [], False
    for a in sys.argv[1:]:
        if skip:
            skip = False
            continue
        if a == "--write-docs":
            continue
        if a == "--page":
            skip = True
            continue
        if a.startswith("--page="):
            continue
        args.append(a)
    return " ".join([".venv/bin/python", "-m", f"tools.{tool}", *map(shlex.quote, args)])


def publish(
    args: argparse.Namespace, tool: str, name: str, text: str, note: str = "", command: str | None = None
) -> Path | None:
    """Write ``text`` as block ``name`` of ``tool`` into the page the options ask for, headed by the
    command that made it (``command``, or this run's ``command_line``) and ``note`` (one line about
    the machine or the data). Returns the page written, or None when neither ``--write-docs`` nor
    ``--page`` was given."""
    page = args.page or (args.default_page if args.write_docs else None)
    if page is None:
        return None
    head = f"Written by `{command or command_line(tool)}`" + (f" ({note})" if note else "") + "."
    replace_block(Path(page), tool, name, f"{head}\n\n{text.strip()}")
    print(f"wrote {tool} {name} into {page}", file=sys.stderr)
    return Path(page)


def slug(*parts: object) -> str:
    """A block name from the run's settings: the truthy parts joined by '-', spaces made '-'."""
    return "-".join(str(p).replace(" ", "-") for p in parts if p not in (None, False, "", 0)) or "default"
