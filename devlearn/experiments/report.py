"""``devlearn experiment report DIR``: figures/, results.json and results.md of an experiment folder
(finished or not), stamped with the commit, the machine and the date."""

from __future__ import annotations

import datetime
import json
from pathlib import Path

from devlearn.errors import UsageError
from devlearn.experiments.aggregate import HAND_EYE_LEARNED, PAPER_VALUES, claims, groups, load_runs
from devlearn.experiments.plots import write_figures
from devlearn.runs.checkpoint import write_bytes_atomic, write_json_atomic
from devlearn.runs.provenance import git_commit, machine

# How the report recognises its own files (and overwrites only those): results.md always holds
# this line's start, results.json always holds a "stamp" object with these keys.
MD_STAMP = "Written by `devlearn experiment report` at commit"
JSON_STAMP = ("commit", "machine", "date")

# The metrics results.md tabulates, in this order (results.json has every metric).
TABLE = ["near_body_test_error", "near_body_test_below_0.1", "near_body_final_G", "near_body_final_train_error",
         "hand_eye_final_error",
         f"hand_eye_epochs_below_{HAND_EYE_LEARNED}", "fig9_developmental_final", "fig9_direct_final",
         "fig9_gap_final", "mobile_test_error", "grasp_near_body", "grasp_mobile", "epochs_fixation",
         "epochs_saccade", "epochs_hand_eye", "epochs_near_body", "epochs_mobile", "tries_hand_eye",
         "tries_near_body", "tries_mobile", "reach_tries", "wall_s", "cpu_s"]


def stamp() -> dict:
    return {"commit": git_commit(), "machine": machine(),
            "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")}


def _cell(s: dict, metric: str) -> str:
    if s["mean"] is None:
        return "-"
    digits = (0 if metric.startswith(("epochs", "tries", "reach", "hand_eye_epochs"))
              else 1 if metric in ("wall_s", "cpu_s") else 4)
    if metric.startswith("grasp") or metric.endswith("below_0.1"):
        return f"{s['mean']:.0%} ± {s['std']:.0%} [{s['n']}]"
    return f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f} [{s['n']}]"


def results_markdown(result: dict, figures: list[Path]) -> str:
    e, r, st = result["engine"] or {}, result["runs"], result["stamp"]
    lines = [f"# Experiment {result['name']}", "",
             f"{MD_STAMP} {st['commit'] or 'unknown'} on {st['machine']}, "
             f"{st['date']}. Engine: {e.get('name', '-')} {e.get('version', '')}, {e.get('nodes', '-')} node(s), "
             f"{e.get('cpus', '-')} CPUs. Runs: {r['total']} in the grid, {r['finished']} finished, "
             f"{r['failed']} failed. Every cell is mean ± std [n runs].", ""]
    gs = result["groups"]
    if gs:
        heads = [f"{g['curriculum']}{''.join(f', {k} = {v}' for k, v in g['overrides'].items())} ({g['profile']})"
                 for g in gs]
        lines += ["| metric | " + " | ".join(heads) + " | paper |", "|---|" + "---|" * len(gs) + "---|"]
        for metric in TABLE:
            cells = [g["metrics"].get(metric, {"mean": None}) for g in gs]
            if all(c["mean"] is None for c in cells):
                continue
            paper = PAPER_VALUES.get(metric, ("",))[0]
            lines.append(f"| {metric} | " + " | ".join(_cell(c, metric) for c in cells) + f" | {paper} |")
        lines.append("")
    if result["claims"]:
        lines += ["## The paper's claims", "",
                  "| claim | setting | paper | ours | n | effect, 95 % CI | p (test) | holds |",
                  "|---|---|---|---|---|---|---|---|"]
        for c in result["claims"]:
            ci = (f"{c['effect']:.4g} [{c['ci95'][0]:.4g}, {c['ci95'][1]:.4g}]" if c["ci95"] else
                  "-" if c["effect"] is None else f"{c['effect']:.4g}")
            why = "too few runs" if c["n"] < 2 else "no spread"
            p = f"{c['p_value']:.3g} ({c['test']})" if c["p_value"] is not None else f"- ({c['test']}: {why})"
            lines.append(f"| {c['claim']} | {c['setting']} | {c['paper']} | {c['ours']} | {c['n']} | {ci} | {p} "
                         f"| {c['holds']} |")
        lines += ["", "holds: yes only when significant at 0.05 in the paper's direction, no when significant "
                  "against it, undecided otherwise.", ""]
    if result["failures"]:
        lines += ["## Failed runs", ""] + [f"- `{k}`: {v}" for k, v in sorted(result["failures"].items())] + [""]
    lines += ["## Figures", ""] + [f"![{p.stem}](figures/{p.name})" for p in figures] + [""]
    return "\n".join(lines)


def _ours(path: Path) -> bool:
    """Whether ``path`` is a results file this report wrote (or is free to write)."""
    if not path.exists():
        return True
    if not path.is_file():
        return False
    try:
        text = path.read_text(encoding="utf-8")
        if path.suffix == ".md":
            return any(line.startswith(MD_STAMP) for line in text.splitlines())
        data = json.loads(text)
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return False
    return isinstance(data, dict) and isinstance(data.get("stamp"), dict) and all(k in data["stamp"]
                                                                                 for k in JSON_STAMP)


def _check_outputs(out: Path) -> None:
    """Refuse before anything is written: an --out that is not a folder, results files someone
    else wrote, a figures/ that is a file."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: is a file, not a folder")
    for name in ("results.json", "results.md"):
        if not _ours(out / name):
            raise UsageError(f"{out / name}: not written by devlearn experiment report; move it away or choose "
                             f"another --out")
    if (out / "figures").exists() and not (out / "figures").is_dir():
        raise UsageError(f"{out / 'figures'}: is a file, not a folder; move it away or choose another --out")


def write_report(root: Path, out: Path | None = None) -> list[Path]:
    """Aggregate the experiment folder ``root`` into ``out`` (default: ``root`` itself)."""
    if not root.is_dir():
        raise UsageError(f"{root}: no such experiment folder")
    out = root if out is None else out
    runs, meta, failures = load_runs(root)
    if not runs:
        raise UsageError(f"{root}: no finished run folder (report.json) in it yet")
    _check_outputs(out)
    gs = groups(runs)
    try:
        figures = write_figures(gs, list((meta or {}).get("swept", {})), out / "figures")
        result = {"name": (meta or {}).get("name", root.name), "stamp": stamp(),
                  "engine": (meta or {}).get("engine"),
                  "runs": {"total": len(meta["runs"]) if meta else len(runs) + len(failures), "finished": len(runs),
                           "failed": len(failures)},
                  "groups": [{k: v for k, v in g.items() if k != "_runs"} for g in gs],
                  "claims": claims(gs), "failures": failures, "figures": [f"figures/{p.name}" for p in figures]}
        written = [write_json_atomic(out / "results.json", result)]
        written.append(write_bytes_atomic(out / "results.md", results_markdown(result, figures).encode()))
    except OSError as e:
        raise UsageError(f"--out {out}: cannot write there ({e.strerror or e})") from None
    return written + figures
