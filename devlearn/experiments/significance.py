"""Whether a paper's claim holds over a group of runs: a named test, an interval, and a verdict.

``holds`` is "yes" only when the test is significant at 0.05 in the paper's direction, "no" when it
is significant against it, and "undecided" otherwise (too few runs, or a difference within noise).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats as st

ALPHA = 0.05


def summary(values: list[float]) -> dict:
    v = clean(values)
    return {"mean": float(np.mean(v)) if v else None, "std": float(np.std(v, ddof=1)) if len(v) > 1 else None,
            "n": len(v)}


def clean(values: list) -> list[float]:
    return [float(x) for x in values if x is not None and math.isfinite(float(x))]


def spread(v: list[float]) -> bool:
    """Whether values differ by more than rounding: a t-test on values equal but for their last bits
    is a division by noise (SciPy warns of catastrophic cancellation)."""
    return len(v) >= 2 and float(np.ptp(v)) > 1e-12 * max(1.0, float(np.max(np.abs(v))))


def verdict(effect: float | None, p: float | None, paper_sign: int) -> str:
    """``paper_sign`` -1 when the paper says the effect is negative (below), +1 when positive."""
    if effect is None or p is None or not math.isfinite(p) or p >= ALPHA or effect == 0:
        return "undecided"
    return "yes" if (effect < 0) == (paper_sign < 0) else "no"


def against_zero(values: list, paper_sign: int = -1) -> dict:
    """One group's per-run differences against zero (``paper_sign``: the sign the paper says they
    have): a one-sample t-test (two-sided)."""
    v = clean(values)
    out = {"groups": {"runs": summary(v)}, "test": "one-sample t-test (two-sided)", "effect": None,
           "ci95": None, "p_value": None}
    if v:
        out["effect"] = float(np.mean(v))
    if spread(v):
        res = st.ttest_1samp(v, 0.0)
        lo, hi = res.confidence_interval(0.95)
        out.update(p_value=float(res.pvalue), ci95=[float(lo), float(hi)])
    out["holds"] = verdict(out["effect"], out["p_value"], paper_sign)
    return out


def against_value(values: list, value: float, paper_sign: int) -> dict:
    """One group's values against a value the paper names (``paper_sign`` -1 for "below"): a
    one-sample t-test (two-sided) of the values minus it."""
    v = clean(values)
    out = against_zero([x - value for x in v], paper_sign)
    return {**out, "groups": {"runs": summary(v)}, "test": f"one-sample t-test against {value:g} (two-sided)"}


def difference(a: list, b: list, names: tuple[str, str], paper_sign: int = -1) -> dict:
    """mean(a) - mean(b) between two groups of runs: Welch's t-test (two-sided), its 95 % interval."""
    va, vb = clean(a), clean(b)
    out = {"groups": {names[0]: summary(va), names[1]: summary(vb)}, "test": "Welch t-test (two-sided)",
           "effect": float(np.mean(va) - np.mean(vb)) if va and vb else None, "ci95": None, "p_value": None}
    if len(va) >= 2 and len(vb) >= 2 and (spread(va) or spread(vb)):
        res = st.ttest_ind(va, vb, equal_var=False)
        lo, hi = res.confidence_interval(0.95)
        out.update(p_value=float(res.pvalue), ci95=[float(lo), float(hi)])
    out["holds"] = verdict(out["effect"], out["p_value"], paper_sign)
    return out


def holm(p_values: list) -> list:
    """Holm's step-down adjustment of a family of p-values (None: a test that could not be made,
    kept as None and not counted in the family): each adjusted p may be read against ALPHA with the
    family's chance of any false "yes" held at ALPHA."""
    tested = sorted((p, i) for i, p in enumerate(p_values) if p is not None)
    out: list = [None] * len(p_values)
    running = 0.0
    for rank, (p, i) in enumerate(tested):
        running = max(running, min(1.0, (len(tested) - rank) * p))
        out[i] = running
    return out


def equivalence(values: list, margin: float, centre: float = 0.0) -> dict:
    """Whether one group's values lie within ``centre ± margin``: two one-sided t-tests (TOST) on the
    values minus ``centre`` (the effect); p is the larger of the two. "yes" when significant (within
    the margin), "no" when the 95 % interval lies wholly outside it, "undecided" otherwise."""
    groups = {"runs": summary(values)}
    v = [x - centre for x in clean(values)]
    out = {"groups": groups, "test": f"two one-sided t-tests, {f'{centre:g} ' if centre else ''}margin ±{margin:g}",
           "effect": float(np.mean(v)) if v else None, "ci95": None, "p_value": None, "holds": "undecided"}
    if not spread(v):
        return out
    lower = st.ttest_1samp(v, -margin, alternative="greater").pvalue
    upper = st.ttest_1samp(v, margin, alternative="less").pvalue
    lo, hi = st.ttest_1samp(v, 0.0).confidence_interval(0.95)
    p = float(max(lower, upper))
    out.update(p_value=p, ci95=[float(lo), float(hi)],
               holds="yes" if p < ALPHA else "no" if lo > margin or hi < -margin else "undecided")
    return out
