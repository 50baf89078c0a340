"""The experiment's figures, after the paper's: every curve the mean over runs with a ±1 std band,
n in the legend. Curves of different lengths (LCAS ends each stage at its own epoch) are averaged
over the runs that reached each epoch, so n at the right of a curve can be smaller than in the legend."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; never a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from devlearn.experiments.aggregate import STAGE_NAMES, SUCCESS_ERROR, run_metrics  # noqa: E402
from devlearn.recording.figures import _save  # noqa: E402

STYLE = {"developmental": "-", "direct": "--"}


def _label(g: dict, what: str = "") -> str:
    over = ", ".join(f"{k.split('.')[-1]}={v}" for k, v in g["overrides"].items())
    return f"{g['curriculum']}{' ' + what if what else ''}{' (' + over + ')' if over else ''}, n={g['n']}"


def band(ax, curves: list[list[float]], label: str, ls: str = "-", color=None, starts: list[int] | None = None) -> None:
    """Mean ± std over runs at each epoch, over the runs that reached it. A curve's first value is
    at epoch 1, or at ``starts[i]`` (e.g. epochs counted from a release)."""
    keep = [i for i, c in enumerate(curves) if c]
    if not keep:
        return
    curves = [curves[i] for i in keep]
    starts = [starts[i] for i in keep] if starts is not None else [1] * len(curves)
    lo, hi = min(starts), max(s + len(c) for s, c in zip(starts, curves, strict=True))
    a = np.full((len(curves), hi - lo), np.nan)
    for i, (s0, c) in enumerate(zip(starts, curves, strict=True)):
        a[i, s0 - lo:s0 - lo + len(c)] = c
    mean = np.nanmean(a, axis=0)
    std = np.nan_to_num(np.nanstd(a, axis=0))
    x = np.arange(lo, hi)
    (line,) = ax.plot(x, mean, ls=ls, lw=1.4, color=color, label=label)
    ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.2, lw=0)


def _axes(title: str, xlabel: str, ylabel: str, log: bool = False, size=(6.0, 3.8)):
    fig, ax = plt.subplots(figsize=size)
    ax.set(title=title, xlabel=xlabel, ylabel=ylabel)
    if log:
        ax.set_yscale("log")
    ax.grid(alpha=0.3)
    return fig, ax


def _finish(fig, ax, path: Path) -> Path:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "no finished run has this curve", ha="center", va="center", transform=ax.transAxes)
    _save(fig, path)
    return path


def fig4(groups: list[dict], path: Path) -> Path:
    """R1's validation error (G) per epoch through hand-eye and near-body. Runs release the wrist and gripper
    at different epochs, so the curves are aligned at the release (epoch 0): hand-eye to the left,
    near-body to the right; a direct run has near-body only, from epoch 1."""
    fig, ax = _axes("R1 through hand-eye and near-body (Fig. 4)", "epoch, counted from the wrist/gripper release",
                    "validation error G (normalised joints)", log=True)
    for g in groups:
        runs = g["_runs"]
        if g["curriculum"] == "developmental":
            lifts = [r.report["comparison"]["lifted_at_epoch"] for r in runs]
            band(ax, [r.report["comparison"]["developmental"] for r in runs],
                 _label(g, f"(hand-eye {np.mean(lifts):.0f} ± {np.std(lifts):.0f} epochs)"),
                 starts=[1 - k for k in lifts])
        else:
            band(ax, [r.report["comparison"]["direct"] for r in runs], _label(g, "(near-body only)"), ls="--")
    ax.axvline(0.5, color="grey", ls=":", lw=1, label="wrist, gripper released")
    ax.axhline(0.05, color="red", lw=0.8, ls="-.", label="0.05 (hand-eye learned, paper)")
    ax.axhline(0.06, color="purple", lw=0.8, ls=":", label="about 0.06 (near-body training error, paper)")
    return _finish(fig, ax, path)


def fig5(groups: list[dict], path: Path) -> Path:
    """Each run's held-out errors sorted, then mean ± std at each rank: the error distribution."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    for ax, net, pool in zip(axes, ("R1", "R2"), ("near-body", "mobile"), strict=True):
        for g in groups:
            curves = [sorted(r.report["networks"][net]["per_sample_error"]) for r in g["_runs"]]
            ok = np.mean([np.mean(np.asarray(c) < SUCCESS_ERROR) for c in curves])
            band(ax, curves, f"{_label(g)}, {ok:.0%} < 0.1", ls=STYLE[g["curriculum"]])
        ax.axhline(SUCCESS_ERROR, color="red", lw=1, ls="--", label="0.1 (success)")
        if net == "R1":
            ax.axhline(0.07, color="purple", lw=0.8, ls=":", label="about 0.07 (mean test error, paper)")
        n_test = max((len(r.report["networks"][net]["per_sample_error"]) for g in groups for r in g["_runs"]),
                     default=0)
        ax.set(title=f"{net} test errors, {n_test} test {pool} samples (Fig. 5)",
               xlabel="test sample (sorted by error)", ylabel="mean abs error")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    _save(fig, path)
    return path


def fig7(groups: list[dict], path: Path) -> Path:
    fig, ax = _axes("Eye-mobile network R2 (Fig. 7)", "epoch", "validation error G (normalised motor)")
    for g in groups:
        band(ax, [r.report["stages"][-1]["G"] for r in g["_runs"]], _label(g), ls=STYLE[g["curriculum"]])
    return _finish(fig, ax, path)


def fig9(groups: list[dict], path: Path) -> Path:
    """Developmental R1 against direct: the baseline trained in each developmental run on the same
    near-body pool for as many epochs (dotted), and the direct curriculum's own R1 (dashed)."""
    fig, ax = _axes("Developmental vs direct (Fig. 9)", "epoch (R1 training)", "validation error (normalised joints)",
                    log=True)
    for g in groups:
        runs = g["_runs"]
        if g["curriculum"] == "developmental":
            band(ax, [r.report["comparison"]["developmental"] for r in runs], _label(g))
            band(ax, [r.report["comparison"]["direct"] for r in runs], _label(g, "run's direct baseline"), ls=":")
        else:
            band(ax, [r.report["comparison"]["direct"] for r in runs], _label(g, "curriculum"), ls="--")
    return _finish(fig, ax, path)


def fig10(groups: list[dict], path: Path) -> Path:
    """Near-body test samples in joint space (shoulder, elbow, wrist), all runs of a curriculum
    pooled; error > 0.1 as triangles, as in the paper."""
    curricula = sorted({g["curriculum"] for g in groups}) or ["developmental"]
    fig = plt.figure(figsize=(5.2 * len(curricula), 4.6))
    for k, curriculum in enumerate(curricula, 1):
        ax = fig.add_subplot(1, len(curricula), k, projection="3d")
        runs = [r for g in groups if g["curriculum"] == curriculum for r in g["_runs"]]
        tests = [r.near_body_test() for r in runs if (r.folder / "pools" / "near_body.npz").is_file()]
        if tests:
            Y = np.concatenate([t[0] for t in tests])
            err = np.concatenate([t[1] for t in tests])
            bad = err > SUCCESS_ERROR
            ax.scatter(*Y[~bad, :3].T, marker="o", s=6, alpha=0.5, label=f"error ≤ 0.1 ({(~bad).sum()})")
            ax.scatter(*Y[bad, :3].T, marker="^", s=18, color="red", label=f"error > 0.1 ({bad.sum()})")
            ax.legend(fontsize=7, title=f"n={len(tests)} runs, {len(Y)} samples", title_fontsize=7)
        ax.set(xlabel="j1 shoulder (normalised)", ylabel="j2 elbow (normalised)", zlabel="j3 wrist (normalised)")
        ax.set_title(f"{curriculum}: near-body test samples (Fig. 10)", fontsize=9)
    _save(fig, path)
    return path


def sample_efficiency(groups: list[dict], path: Path) -> Path:
    """R1's held-out near-body error against the near-body training samples, and against every arm
    try the curriculum made (hand-eye + near-body): on a robot tries cost, epochs do not."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    for curriculum in ("developmental", "direct"):
        points = [(run_metrics(r), r) for g in groups if g["curriculum"] == curriculum for r in g["_runs"]]
        if not points:
            continue
        n_runs = len(points)
        for ax, xkey in zip(axes, ("near_body_train_samples", "reach_tries"), strict=True):
            xs = sorted({m["near_body_train_samples"] for m, _ in points})
            rows = [[m for m, _ in points if m["near_body_train_samples"] == x] for x in xs]
            x = [np.mean([m[xkey] for m in row]) for row in rows]
            y = [np.mean([m["near_body_test_error"] for m in row]) for row in rows]
            e = [np.std([m["near_body_test_error"] for m in row]) for row in rows]
            ax.errorbar(x, y, yerr=e, fmt="o" + STYLE[curriculum], capsize=3, label=f"{curriculum}, n={n_runs}")
    n_test = max((r.config["learner"]["near_body"]["test_samples"] for g in groups for r in g["_runs"]), default=0)
    for ax, xlabel in zip(axes, ("near-body training samples", "arm tries (hand-eye + near-body)"), strict=True):
        ax.set(xlabel=xlabel, ylabel=f"R1 error on {n_test} unseen samples", title="Sample efficiency",
               xscale="log")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    _save(fig, path)
    return path


def sweep(groups: list[dict], key: str, path: Path) -> Path:
    """One swept key: stage lengths, tries, final errors and grasp success against its value."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    panels = [("epochs per stage", [f"epochs_{s}" for s in STAGE_NAMES.values()]),
              ("tries", ["tries_hand_eye", "tries_near_body", "tries_mobile"]),
              ("final test error", ["near_body_test_error", "mobile_test_error"]),
              ("grasp success", ["grasp_near_body", "grasp_mobile"])]
    for ax, (title, metrics) in zip(axes.flat, panels, strict=True):
        for curriculum in ("developmental", "direct"):
            mine = [g for g in groups if g["curriculum"] == curriculum and key in g["overrides"]]
            if not mine:
                continue
            values = sorted({json.dumps(g["overrides"][key]) for g in mine})
            numeric = all(isinstance(json.loads(v), int | float) for v in values)
            if numeric:
                values.sort(key=json.loads)
            else:  # list or text values: one category each, in the order of their text
                ax.set_xticks(range(len(values)), values, fontsize=7)
            for metric in metrics:
                xs, ys, es = [], [], []
                for v in values:
                    cells = [run_metrics(r).get(metric) for g in mine if json.dumps(g["overrides"][key]) == v
                             for r in g["_runs"]]
                    cells = [c for c in cells if c is not None]
                    if cells:
                        xs.append(json.loads(v) if numeric else values.index(v))
                        ys.append(np.mean(cells))
                        es.append(np.std(cells))
                if xs:
                    n = sum(g["n"] for g in mine)
                    ax.errorbar(xs, ys, yerr=es, fmt="o" + STYLE[curriculum], capsize=3,
                                label=f"{metric} ({curriculum}, n={n})")
        ax.set(title=title, xlabel=key)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    fig.suptitle(f"sweep of {key} (others at their spec values; mean ± std over runs)")
    _save(fig, path)
    return path


def write_figures(groups: list[dict], swept: list[str], folder: Path) -> list[Path]:
    out = [fig4(groups, folder / "fig4.png"), fig5(groups, folder / "fig5.png"), fig7(groups, folder / "fig7.png"),
           fig9(groups, folder / "fig9.png"), fig10(groups, folder / "fig10.png"),
           sample_efficiency(groups, folder / "sample_efficiency.png")]
    out += [sweep(groups, key, folder / f"sweep_{key}.png") for key in swept]
    return out

