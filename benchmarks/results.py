"""Where benchmarks publish: each writes one section, ``docs/results/<name>.md``, stamped with the
command that wrote it and the commit, machine and date; ``docs/results.md`` is rebuilt from the
sections every time, so no figure in it is typed by hand."""

from __future__ import annotations

import re
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from devlearn.runs.provenance import stamp

ROOT = Path(__file__).resolve().parents[1]


SECTIONS = ROOT / "docs" / "results"
INDEX = ROOT / "docs" / "results.md"
HEADER = """# Results

Generated: every section below is written by the script it names (under `benchmarks/`), stamped with
the commit, machine and date it was measured on; nothing here is typed by hand.
Rerun a script to refresh its section. The machine here is a shared 2-core VM, so speed figures are
given as ratios measured side by side in one run wherever the comparison allows it.
"""


def table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def publish(name: str, title: str, body: str, argv: Sequence[str] | None = None) -> Path:
    """Write section ``name`` and rebuild the index. ``argv`` defaults to this process's command line."""
    argv = list(sys.argv if argv is None else argv)
    script = Path(argv[0])
    try:
        script = script.resolve().relative_to(ROOT)
    except ValueError:
        pass
    command = shlex.join([*([] if script.suffix == ".sh" else ["python"]), str(script), *argv[1:]])
    SECTIONS.mkdir(parents=True, exist_ok=True)
    path = SECTIONS / f"{name}.md"
    path.write_text(f"## {title}\n\n_Written by `{command}`; {stamp()}._\n\n{body.strip()}\n")
    rebuild_index()
    return path


def rebuild_index() -> None:
    """docs/results.md: the header and every section, its relative links (figures beside the
    section) re-rooted at docs/."""
    relative_link = re.compile(r"\]\((?![a-z]+:|/|#)")
    parts = [HEADER] + [relative_link.sub("](results/", s.read_text()) for s in sorted(SECTIONS.glob("*.md"))]
    INDEX.write_text("\n".join(parts))
