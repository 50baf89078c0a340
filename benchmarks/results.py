"""Where benchmarks publish: each writes one section, ``docs/results/<name>.md``, stamped with the
command that wrote it and the commit, machine and date; ``docs/results.md`` is rebuilt every time
as the index of the sections (a link and a stamp each), so no figure is written twice."""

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

Generated: every page linked below is written by the script it names (under `benchmarks/`), stamped
with the commit, machine and date it was measured on; nothing in them is typed by hand, except where a
page says so. Rerun a script to refresh its page. The machine here is a shared 2-core VM, so speed figures are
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
    if script.suffix == ".py" and script.parent.name == "benchmarks":  # run as a module of the package
        runner = ["python", "-m", f"benchmarks.{script.stem}"]
    else:
        runner = [*([] if script.suffix == ".sh" else ["python"]), str(script)]
    command = shlex.join([*runner, *argv[1:]])
    SECTIONS.mkdir(parents=True, exist_ok=True)
    path = SECTIONS / f"{name}.md"
    path.write_text(f"## {title}\n\n_Written by `{command}`; {stamp()}._\n\n{body.strip()}\n")
    rebuild_index()
    return path


def rebuild_index() -> None:
    """docs/results.md: the header and one line per page: its title, a link, and how it was made."""
    lines = [HEADER]
    for page in sorted(SECTIONS.glob("*.md")):
        text = page.read_text()
        title = re.search(r"^#+ (.+)$", text, flags=re.M)
        made = re.search(r"^_(.+?)_\s*$", text, flags=re.M | re.S)
        made_line = " ".join(made.group(1).split()) if made else ""
        lines.append(f"- [{title.group(1) if title else page.stem}](results/{page.name}): {made_line}")
    INDEX.write_text("\n".join(lines) + "\n")
