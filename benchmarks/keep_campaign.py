"""Keep a campaign's runs in the repository (issue 24): from an experiment folder, the files that
replay and the report read (config.json, report.json, pools/, networks/ of every finished run;
experiment.json, attempts.json, spec.toml), the last checkpoint of every half-finished run, into
docs/results/campaign/<profile>/, and that folder's README with what is there and how to go on.

    python -m benchmarks.keep_campaign /work/campaign/default

A finished run's checkpoint, figures and recordings are left out (regenerated, or too large). A
copy of a kept folder is still an experiment folder: `devlearn experiment run SPEC --out COPY`, at
the commit it names, runs only the runs not kept yet, resuming the half-finished ones from their
checkpoints, and keeping COPY adds them. Keep while the campaign is paused (SIGSTOP its runs) or
between stages: a checkpoint is copied as its manifest names it.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
from pathlib import Path

from benchmarks.results import SECTIONS
from devlearn.runs.checkpoint import MANIFEST
from devlearn.runs.provenance import stamp

KEEP_TOP = ("experiment.json", "attempts.json", "spec.toml")
KEEP_RUN = ("config.json", "report.json")
KEEP_DIRS = ("pools", "networks")
DEST = SECTIONS / "campaign"


def keep(source: Path) -> Path:
    meta = json.loads((source / "experiment.json").read_text())
    dest = DEST / meta["profile"]
    finished = sorted(p.parent for p in (source / "runs").glob("*/report.json"))
    for name in KEEP_TOP:
        if (source / name).is_file():
            dest.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source / name, dest / name)
    for run in finished:
        out = dest / "runs" / run.name
        out.mkdir(parents=True, exist_ok=True)
        for name in KEEP_RUN:
            shutil.copy2(run / name, out / name)
        for sub in KEEP_DIRS:
            if (run / sub).is_dir():
                shutil.copytree(run / sub, out / sub, dirs_exist_ok=True)
        drop_checkpoint(out)  # kept while it was half-finished
    for run in sorted(p.parent for p in (source / "runs").glob(f"*/{MANIFEST}")):
        if run not in finished:
            keep_checkpoint(run, dest / "runs" / run.name)
    write_readme(meta, [r.name for r in finished])
    return dest


def keep_checkpoint(run: Path, out: Path) -> None:
    """A half-finished run's folder as its last checkpoint names it (manifest, the files it lists,
    config.json), replacing the one kept before."""
    files = json.loads((run / MANIFEST).read_text())["files"].values()
    torn = [f["path"] for f in files if not (run / f["path"]).is_file()
            or hashlib.sha256((run / f["path"]).read_bytes()).hexdigest() != f["sha256"]]
    if torn:
        raise SystemExit(f"{run}: {torn[0]} is not the file its checkpoint names (being written? pause the run "
                         "and keep again)")
    names = [MANIFEST, "config.json", *(f["path"] for f in files)]
    shutil.rmtree(out, ignore_errors=True)
    for name in names:
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(run / name, out / name)


def drop_checkpoint(out: Path) -> None:
    if (out / MANIFEST).is_file():
        for f in json.loads((out / MANIFEST).read_text())["files"].values():
            (out / f["path"]).unlink(missing_ok=True)
        (out / MANIFEST).unlink()


def write_readme(meta: dict, added: list[str]) -> None:
    rows = []
    for profile in sorted(p.name for p in DEST.iterdir() if (p / "experiment.json").is_file()):
        m = json.loads((DEST / profile / "experiment.json").read_text())
        done = sorted(p.parent.name for p in (DEST / profile / "runs").glob("*/report.json"))
        missing = [r["id"] for r in m["runs"] if r["id"] not in done]
        rows.append(f"| `{profile}` | `{m['name']}` | {m['code']['commit']} | {len(done)} of {len(m['runs'])} | "
                    f"{', '.join(missing) or '-'} |")
    DEST.joinpath("README.md").write_text("\n".join([
        "# The campaign's runs (issue 24)", "",
        f"_Written by `python -m benchmarks.keep_campaign`; {stamp()}._", "",
        "Each folder is an experiment folder: config.json, report.json, the sample pools and the networks of "
        "each finished run (its checkpoints, figures and recordings are not kept), and the last checkpoint of "
        "each half-finished one, from which the next `experiment run` resumes it. `devlearn replay` and "
        "`devlearn experiment replay` read them; `python -m benchmarks.publish_claims` turns them into "
        "[paper-claims.md](../paper-claims.md).", "",
        "| folder | spec | commit | finished | still to run |", "|---|---|---|---|---|", *rows, "",
        "To run the rest on a fresh machine: install the folder's commit beside main (an experiment folder "
        "refuses other code), run its spec into a copy of the folder (the kept runs are skipped, the half-finished "
        "resumed), and keep "
        "the copy from main:", "",
        "```",
        "git worktree add ../campaign COMMIT && python -m venv ../venv-campaign",
        "../venv-campaign/bin/pip install -e '../campaign[experiments]'",
        "cp -r docs/results/campaign/paper /tmp/campaign-paper",
        "../venv-campaign/bin/devlearn experiment run campaign-paper --out /tmp/campaign-paper",
        "python -m benchmarks.keep_campaign /tmp/campaign-paper",
        "```", ""]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("source", type=Path, help="an experiment folder (devlearn experiment run --out)")
    args = ap.parse_args(argv)
    print(f"kept in {keep(args.source)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
