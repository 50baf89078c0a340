"""The paper answered (issue 24): every claim of the campaign's runs with its test, and the studies
the paper lacks, replayed from the same runs, published to docs/results/paper-claims.md.

    python -m benchmarks.publish_claims docs/results/campaign/default docs/results/campaign/paper

For each campaign folder (an experiment folder of finished runs, one profile, both curricula):
its report (Figs. 4, 5, 7, 9, 10 and their claims), and each study of STUDIES replayed over its runs
with `devlearn experiment replay` into --work (resumable: a finished replay is not redone). The page
holds one table of claims, the figures, and per study a table and a paragraph whose every number is
computed here from the runs.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from benchmarks.bench_replay import learned, replay_cpu
from benchmarks.results import ROOT, SECTIONS, publish, table
from devlearn.app.run import first_difference
from devlearn.experiments import significance
from devlearn.experiments.aggregate import claims, groups, load_runs, run_metrics
from devlearn.experiments.folder import ExperimentFolder, read_meta
from devlearn.experiments.report import write_report
from devlearn.runs.provenance import git_commit

NAME = "paper-claims"
FIGURES = ("fig4", "fig5", "fig7", "fig9", "fig10")
STUDIES = ("replay-development", "sample-efficiency", "replay-lcas", "replay-fig9-long")
ERROR = "near_body_test_error"
PAPER_EPS = 0.5  # the paper's eps of Sat(i)


def finished_replay(source: Path, study: str, out: Path) -> bool:
    """Whether OUT holds STUDY replayed from SOURCE with every run finished. Its replays are used as
    they are, on whatever code made them (the page names it): resuming would refuse other code, yet
    the page's own code, which reads them, may be newer."""
    meta = read_meta(out) if out.is_dir() else None
    folder = ExperimentFolder(out)
    return (meta is not None and meta.get("name") == study and meta.get("replay_of") is not None
            and Path(meta["replay_of"]).resolve() == source.resolve()
            and all(folder.finished(r["id"]) for r in meta["runs"]))


def replay_study(source: Path, study: str, out: Path, workers: int) -> Path:
    """``devlearn experiment replay SOURCE STUDY --out OUT``, unless OUT already holds it finished."""
    if finished_replay(source, study, out):
        return out
    argv = [sys.executable, "-m", "devlearn", "experiment", "replay", str(source), study, "--out", str(out),
            "--workers", str(workers)]
    done = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if done.returncode:
        raise SystemExit(f"{' '.join(argv[2:])}: {done.stderr.strip().splitlines()[-1]}")
    return out


def per_run(runs: list, key: str) -> list:
    return [run_metrics(r).get(key) for r in runs]


def cell(values: list, digits: int = 4) -> str:
    s = significance.summary(values)
    if s["mean"] is None:
        return "-"
    return f"{s['mean']:.{digits}f} ± {s['std'] or 0:.{digits}f} [{s['n']}]"


def verdict_cells(c: dict) -> list[str]:
    ci = f"{c['effect']:+.4g} [{c['ci95'][0]:+.4g}, {c['ci95'][1]:+.4g}]" if c.get("ci95") else "-"
    p = f"{c['p_value']:.2g}" if c.get("p_value") is not None else "-"
    return [ci, f"{p} ({c['test']})", f"**{c['holds']}**"]


def claim_rows(result: dict, setting: str | None = None) -> list[list[str]]:
    return [[c["claim"], setting or c["setting"], c["paper"], c["ours"], *verdict_cells(c)] for c in result["claims"]]


def _order(level):
    """Levels in their natural order: numbers by value (6 before 40), then text."""
    if isinstance(level, tuple):
        return tuple(_order(x) for x in level)
    return (0, level, "") if isinstance(level, int | float) and not isinstance(level, bool) else (1, 0, str(level))


def split_by(runs: list, key) -> dict:
    out: dict = {}
    for r in runs:
        out.setdefault(key(r), []).append(r)
    return dict(sorted(out.items(), key=lambda kv: _order(kv[0])))


def main_effects(runs: list, factors: dict, metric: str = ERROR) -> list[dict]:
    """Each factor's effect on ``metric``: the runs at its first level against those at its last, pooled
    over the other factors (Welch). ``factors``: name -> function of a run giving its level."""
    out = []
    for name, level in factors.items():
        by = split_by(runs, level)
        if len(by) < 2:
            continue
        (a, ra), (b, rb) = list(by.items())[0], list(by.items())[-1]
        d = significance.difference(per_run(ra, metric), per_run(rb, metric), (str(a), str(b)))
        out.append({"factor": name, "levels": f"{a} - {b}", **d})
    return out


def effects_table(effects: list[dict]) -> str:
    return table(["factor", "levels (first - last)", "effect on R1 test error, 95 % CI", "p (test)"],
                 [[e["factor"], e["levels"], *verdict_cells(e)[:2]] for e in effects])


def decides(effects: list[dict], what: str) -> str:
    """One generated sentence: the factor with the largest significant effect, and the others."""
    ranked = sorted(effects, key=lambda e: -abs(e["effect"] or 0))
    sig = [e for e in ranked if e["p_value"] is not None and e["p_value"] < significance.ALPHA]
    if not sig:
        return f"No factor changes {what} significantly at 0.05 on these runs."
    top = sig[0]
    rest = "; ".join(f"{e['factor']} {e['effect']:+.4f} (p {e['p_value']:.2g})" for e in ranked if e is not top)
    return (f"**{top['factor']} decides {what}**: {top['levels']} moves it by {top['effect']:+.4f} "
            f"(95 % CI {top['ci95'][0]:+.4f} to {top['ci95'][1]:+.4f}, p {top['p_value']:.2g}); the others: {rest}.")


def override(key: str):
    return lambda r: r.overrides.get(key)


def development_section(runs: list) -> list[str]:
    rows = []
    for (opt, centres), rs in split_by(runs, lambda r: (r.overrides.get("r1.optimizer"),
                                                        r.overrides.get("r1.centres"))).items():
        by = split_by(rs, lambda r: r.curriculum)
        dev, direct = by.get("developmental", []), by.get("direct", [])
        d = significance.difference(per_run(dev, ERROR), per_run(direct, ERROR), ("developmental", "direct"))
        rows.append([opt, centres, cell(per_run(dev, ERROR)), cell(per_run(direct, ERROR)), *verdict_cells(d)])
    effects = main_effects(runs, {"optimiser": override("r1.optimizer"), "R1 centres": override("r1.centres"),
                                  "curriculum": lambda r: r.curriculum})
    return ["R1's near-body test error when the same pools are learned again with each optimiser and number "
            "of R1 centres, in both curricula (`replay-development`). holds: developmental below direct.", "",
            table(["optimiser", "R1 centres", "developmental", "direct", "developmental - direct, 95 % CI",
                   "p (test)", "holds"], rows), "", effects_table(effects), "", decides(effects, "R1's error"), ""]


def fig10_section(study_claims: list[dict]) -> list[str]:
    """Fig. 10's claim at each point of ``replay-development`` (its runs' claims), where fewer
    centres or plain descent make the large errors that the campaign's own networks may not; Holm
    over the points tested."""
    found = [c for c in study_claims if c["claim"].startswith("Fig. 10")]
    adjusted = significance.holm([c["p_value"] for c in found])
    verdicts = [significance.verdict(c["effect"], p, +1) for c, p in zip(found, adjusted, strict=True)]
    rows = [[c["setting"], c["ours"], *verdict_cells(c), f"{p:.2g}" if p is not None else "-", f"**{v}**"]
            for c, p, v in zip(found, adjusted, verdicts, strict=True)]
    tested = sum(p is not None for p in adjusted)
    return [f"Fig. 10 (\"{found[0]['paper']}\") at each point of `replay-development`. Holm's adjustment is over "
            f"the {tested} points where a test could be made; with it the claim holds at "
            f"**{verdicts.count('yes')} of {len(found)}** points (against it at {verdicts.count('no')}).", "",
            table(["setting", "ours: rate gap (mean ± std [n])", "effect, 95 % CI", "p (test)", "holds alone",
                   "p, Holm", "holds, Holm"], rows), ""] if found else []


def samples_section(runs: list, figure: str | None) -> list[str]:
    rows = []
    for n, rs in split_by(runs, lambda r: r.config["learner"]["near_body"]["train_samples"]).items():
        by = split_by(rs, lambda r: r.curriculum)
        dev, direct = by.get("developmental", []), by.get("direct", [])
        d = significance.difference(per_run(dev, ERROR), per_run(direct, ERROR), ("developmental", "direct"))
        rows.append([n, cell(per_run(dev, ERROR)), cell(per_run(dev, "reach_tries"), 0),
                     cell(per_run(direct, ERROR)), cell(per_run(direct, "reach_tries"), 0), *verdict_cells(d)])
    return ["R1's test error against the number of near-body training samples, the first N of each run's own "
            "(`sample-efficiency`); arm tries count a developmental run's hand-eye samples too. holds: "
            "developmental below direct.", "",
            table(["near-body samples", "developmental error", "arm tries", "direct error", "arm tries",
                   "developmental - direct, 95 % CI", "p (test)", "holds"], sorted(rows, key=lambda r: int(r[0]))),
            "", *([f"![sample efficiency]({figure})", ""] if figure else [])]


def lcas_section(runs: list, campaign: list) -> list[str]:
    keys = ("lcas.psi", "lcas.eps", "lcas.phi")
    rows = [[*point, cell(per_run(rs, "epochs_hand_eye"), 0), cell(per_run(rs, "epochs_near_body"), 0),
             cell(per_run(rs, ERROR)), cell(per_run(rs, "mobile_test_error"))]
            for point, rs in split_by(runs, lambda r: tuple(r.overrides.get(k) for k in keys)).items()]
    changes = [v for v in per_run(campaign, "lcas_largest_G_change") if v is not None]
    epochs = {k.split(".")[1]: main_effects(runs, {k: override(k)}, "epochs_near_body") for k in keys}
    errors = main_effects(runs, {k: override(k) for k in keys})
    largest = max(changes) if changes else None
    return [
        "Sat(i) needs |G(i) - G(i - psi)| < eps and G(i) < phi. "
        + (f"Over every stage of the campaign's {len(changes)} runs, the largest |G(i) - G(i - psi)| at an "
           f"epoch where Sat is checked is **{largest:.4f}** (median of the runs' largest "
           f"{np.median(changes):.4f}): " + (f"the paper's eps = {PAPER_EPS} never binds in our units, so the "
                                             "sweep goes down to where it can." if largest < PAPER_EPS else
                                             f"the paper's eps = {PAPER_EPS} can bind.")
           if changes else "No run has the curves to measure G's changes."), "",
        "The developmental runs replayed at each point of the grid (`replay-lcas`):", "",
        table(["psi", "eps", "phi", "hand-eye epochs", "near-body epochs", "R1 test error", "R2 test error"], rows), "",
        table(["key", "levels (first - last)", "effect on near-body epochs, 95 % CI", "p (test)"],
              [[e["factor"], e["levels"], *verdict_cells(e)[:2]] for es in epochs.values() for e in es]), "",
        effects_table(errors), "", decides(errors, "R1's error"), ""]


def today(runs: list, out: Path) -> str:
    """Whether this checkout, replaying each curriculum's first run with its own profile, learns the kept
    run's bits: the runs were made on an older commit, and only then do they describe this learner."""
    diffs = {}
    for _, run in sorted({r.curriculum: r for r in reversed(runs)}.items()):  # each curriculum's first run
        shutil.rmtree(out / run.id, ignore_errors=True)  # a replay writes a new folder
        _, now = replay_cpu(ROOT, run.folder, out / run.id, "--no-figures")
        diffs[run.id] = first_difference(learned(run.report), learned(now))
    found = "; ".join(f"`{k}` {'learns the kept bits' if d is None else f'differs ({d})'}" for k, d in diffs.items())
    verdict = ("the runs describe this commit's learner" if not any(diffs.values())
               else "the runs describe the learner of the commit that made them, not this one")
    return (f"Replayed at commit {git_commit()} with its own profile (stages 3-5, networks, Fig. 9): {found}; "
            f"so {verdict}.")


def profile_section(campaign: Path, work: Path, workers: int) -> tuple[list[list[str]], list[str]]:
    """The claim rows and the page's section of one campaign folder."""
    runs, meta, _ = load_runs(campaign)
    if not runs:
        raise SystemExit(f"{campaign}: no finished run")
    profile = runs[0].report.get("profile")
    out = work / profile
    write_report(campaign, out / "campaign")
    result = json.loads((out / "campaign" / "results.json").read_text())
    rows = claim_rows(result)
    pics = SECTIONS / NAME / profile
    pics.mkdir(parents=True, exist_ok=True)
    for fig in FIGURES:
        shutil.copy2(out / "campaign" / "figures" / f"{fig}.png", pics / f"{fig}.png")
    counts = {c: sum(r.curriculum == c for r in runs) for c in ("developmental", "direct")}
    commits = sorted({str((r.report.get("devlearn") or {}).get("commit")) for r in runs})
    lines = [f"### Profile `{profile}`", "",
             f"{len(runs)} of {len(meta['runs']) if meta else len(runs)} runs finished "
             f"({counts['developmental']} developmental, {counts['direct']} direct), made at commit "
             f"{', '.join(commits)}; folder `{campaign}`.", "",
             today(runs, out / "today"), "",
             " ".join(f"![{fig}]({NAME}/{profile}/{fig}.png)" for fig in FIGURES), ""]
    if meta and len(runs) < len(meta["runs"]):  # its replays would be redone when the rest finish
        return rows, lines + [f"Its studies are replayed once all {len(meta['runs'])} runs are finished "
                              f"(`docs/results/campaign/README.md` says how to run the rest).", ""]
    studies = {s: replay_study(campaign, s, out / s, workers) for s in STUDIES}
    made = sorted({str((read_meta(f) or {}).get("code", {}).get("commit")) for f in studies.values()})
    lines += [f"Its studies replayed at commit {', '.join(made)}.", ""]
    write_report(studies["replay-fig9-long"])
    long = json.loads((studies["replay-fig9-long"] / "results.json").read_text())
    # Its first 2,000 epochs are the campaign's own: only "after 2,000 epochs" is new.
    late = [c for c in long["claims"] if c["claim"].startswith("Fig. 9 after")]
    rows += claim_rows({"claims": late}, f"{profile}, developmental, replayed with lcas.max_epochs = 5000")
    if not late:
        epochs = cell(per_run(load_runs(studies["replay-fig9-long"])[0], "epochs_near_body"), 0)
        lines += [f"Fig. 9's \"after 2,000 epochs the two end close\" does not apply: replayed with up to 5,000 "
                  f"epochs, LCAS ends the near-body stage after {epochs} epochs.", ""]
    dev_runs = load_runs(studies["replay-development"])[0]
    sample_runs = load_runs(studies["sample-efficiency"])[0]
    write_report(studies["sample-efficiency"])
    shutil.copy2(studies["sample-efficiency"] / "figures" / "sample_efficiency.png", pics / "sample_efficiency.png")
    lines += ["#### When does development help?", "", *development_section(dev_runs),
              "#### Fig. 10 where the networks make large errors", "", *fig10_section(claims(groups(dev_runs))),
              *samples_section(sample_runs, f"{NAME}/{profile}/sample_efficiency.png"),
              "#### The LCAS parameters", "", *lcas_section(load_runs(studies["replay-lcas"])[0], runs)]
    return rows, lines


def page(campaigns: list[Path], work: Path, workers: int) -> str:
    rows, sections = [], []
    for folder in campaigns:
        r, s = profile_section(folder, work, workers)
        rows += r
        sections += s
    return "\n".join([
        "Every claim the paper makes of its figures, tested over the campaign's runs (n per curriculum in "
        "each row), and the studies it leaves out, replayed from the same runs' sample pools. The test error is "
        "on samples no decision used (LCAS and G read the validation set). **holds**: yes only when the test "
        "is significant at 0.05 in the paper's direction, no when significant against it, undecided otherwise.",
        "", table(["claim", "setting", "paper", "ours (mean ± std [n])", "effect, 95 % CI", "p (test)", "holds"],
                  rows), "", *sections])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaigns", nargs="+", type=Path, help="campaign folders (experiment folders of finished runs)")
    ap.add_argument("--work", type=Path, default=None,
                    help="where the replays and reports go (default runs/paper-claims-COMMIT: a replay folder "
                         "is finished on the code that began it)")
    ap.add_argument("--workers", type=int, default=2, help="replays at once")
    args = ap.parse_args(argv)
    args.work = args.work or Path(f"runs/paper-claims-{git_commit() or 'nogit'}")
    path = publish(NAME, "The paper's claims, tested", page(args.campaigns, args.work, args.workers))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
