"""PNG figures of a run, after the paper: training curves per stage (Figs 4 and 7), test error
per sample (Fig 5) and developmental against direct training (Fig 9)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; never a window
import matplotlib.pyplot as plt  # noqa: E402


def _save(fig, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(path)


def training_curves(report: dict, path: Path) -> None:
    stages = report["stages"]
    fig, axes = plt.subplots(1, len(stages), figsize=(3.2 * len(stages), 3.0))
    for ax, st in zip(axes, stages, strict=True):
        ax.set_title(f"{st['ability']}\n({st['constraint']})", fontsize=9)
        ax.set_xlabel("epoch")
        if not st["G"]:  # lifted with the next stage (direct curriculum)
            ax.text(0.5, 0.5, "lifted with\nthe next stage", ha="center", va="center", transform=ax.transAxes)
            continue
        ax.plot(range(1, len(st["G"]) + 1), st["G"], lw=1.2)
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("global excitation G(i)")
    _save(fig, path)


def hand_eye_curve(report: dict, path: Path) -> None:
    """Fig. 4: R1's error through hand-eye and near-body; the wrist/gripper lift is marked."""
    c = report["comparison"]
    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    if c["developmental"] is None:  # a direct run: R1 learned near-body grasping without hand-eye
        ax.plot(range(1, len(c["direct"]) + 1), c["direct"], label="direct (R1, no hand-eye stage)")
    else:
        ax.plot(range(1, len(c["developmental"]) + 1), c["developmental"], label="developmental (R1)")
        ax.axvline(c["lifted_at_epoch"] + 0.5, color="grey", ls="--", lw=1, label="wrist, gripper released")
    ax.set(xlabel="epoch", ylabel="test error (normalised joints)", title="Hand-eye -> near-body (Fig. 4)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, path)


def comparison(report: dict, path: Path) -> None:
    c = report["comparison"]
    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    for name, ls in (("developmental", "-"), ("direct", ":")):
        if c[name] is not None:
            ax.plot(range(1, len(c[name]) + 1), c[name], ls=ls, label=name)
    ax.set(xlabel="epoch", ylabel="test error (normalised joints)", title="Developmental vs direct (Fig. 9)",
           yscale="log")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, path)


def mobile_curve(report: dict, path: Path) -> None:
    g = report["stages"][-1]["G"]
    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    ax.plot(range(1, len(g) + 1), g)
    ax.set(xlabel="epoch", ylabel="test error (normalised motor)", title="Eye-mobile network R2 (Fig. 7)")
    ax.grid(alpha=0.3)
    _save(fig, path)


def test_errors(report: dict, path: Path) -> None:
    """Fig. 5: error of each held-out sample; the paper's 0.1 success line."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
    for ax, name in zip(axes, ("R1", "R2"), strict=True):
        err = report["networks"][name]["per_sample_error"]
        ax.plot(range(1, len(err) + 1), err, "o", ms=2.5)
        ax.axhline(0.1, color="red", lw=1, ls="--", label="0.1")
        ax.set(xlabel="test sample", ylabel="mean abs error", title=f"{name} test errors (Fig. 5)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    _save(fig, path)


def write_figures(report: dict, folder: Path) -> list[Path]:
    out = []
    for name, fn in (("training_curves", training_curves), ("hand_eye_near_body", hand_eye_curve),
                     ("developmental_vs_direct", comparison), ("mobile_r2", mobile_curve),
                     ("test_errors", test_errors)):
        path = folder / f"{name}.png"
        fn(report, path)
        out.append(path)
    return out
