"""From run folders to numbers: each run's metrics, groups of runs (same curriculum and overrides),
mean +- std [n], and the paper's claims checked against them.

Reads only run folders (report.json, config.json, pools/), plus experiment.json when there is one
(for the grid's overrides), so it works on a half-finished experiment and on run folders copied
from elsewhere.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from devlearn.errors import UsageError
from devlearn.experiments import significance
from devlearn.experiments.folder import REPORT_FILE, read_attempts, read_meta, read_object

SUCCESS_ERROR = 0.1  # the paper: an average error below 0.1 is a success on robot hardware
HAND_EYE_LEARNED = 0.05  # the paper: hand-eye is learned when R1's error is below 0.05 (after ~500 epochs)
STAGE_NAMES = {"visual_resolution": "fixation", "eye_joint": "saccade", "shoulder_elbow": "hand_eye",
               "wrist_gripper": "near_body", "wheel": "mobile"}


@dataclass
class Run:
    id: str
    folder: Path
    report: dict
    config: dict
    overrides: dict = field(default_factory=dict)

    @property
    def curriculum(self) -> str:
        return self.report.get("curriculum", "developmental")

    def stage(self, name: str) -> dict:
        return next(s for s in self.report["stages"] if s["constraint"] == name)

    def near_body_pool(self):
        from devlearn.learning.learner import SamplePool

        return SamplePool.load(self.folder / "pools" / "near_body.npz")

    def near_body_test(self, pool=None) -> tuple[np.ndarray, np.ndarray]:
        """R1's held-out near-body samples (normalised joints) and each one's error, in the order the
        run's report lists them: the pool (read from the run unless given) split again exactly as the
        run split it."""
        pool = pool if pool is not None else self.near_body_pool()
        near = self.config["learner"]["near_body"]
        # A run from before validation sets held out one set, its test set: no validation samples.
        Y = pool.split(near.get("validation_samples", 0), near["test_samples"], self.report["seed"]).Y_test
        return Y, np.asarray(self.report["networks"]["R1"]["per_sample_error"])


def _first_below(curve: list[float], level: float) -> int | None:
    return next((i + 1 for i, g in enumerate(curve) if g < level), None)


def run_metrics(run: Run) -> dict[str, float | None]:
    """Every per-run number the report aggregates (None where it does not apply, e.g. hand-eye in a
    direct run)."""
    r = run.report
    m: dict[str, float | None] = {}
    r1_err = np.asarray(r["networks"]["R1"]["per_sample_error"])
    m["near_body_test_error"] = r["networks"]["R1"]["test_error"]
    m["near_body_test_below_0.1"] = float((r1_err < SUCCESS_ERROR).mean())
    m["mobile_test_error"] = r["networks"]["R2"]["test_error"]
    hand_eye, near = run.stage("shoulder_elbow"), run.stage("wrist_gripper")
    m["hand_eye_final_error"] = hand_eye["G_final"]
    below = _first_below(hand_eye["G"], HAND_EYE_LEARNED) if hand_eye["G"] else None
    m[f"hand_eye_epochs_below_{HAND_EYE_LEARNED}"] = below
    m["near_body_final_G"] = near["G_final"]
    m["near_body_final_train_error"] = near["train_error"][-1] if near.get("train_error") else None
    # Fig. 7: R1's curve (hand-eye then near-body; near-body alone in a direct run) against R2's.
    r1_curve, r2_curve = list(hand_eye["G"]) + list(near["G"]), run.stage("wheel")["G"]
    if r1_curve and r2_curve:
        def fall(curve):
            return (curve[0] - curve[min(FIG7_EPOCHS, len(curve)) - 1]) / curve[0] if curve[0] else None

        m["fig7_start_gap"] = r2_curve[0] - r1_curve[0]
        f1, f2 = fall(r1_curve), fall(r2_curve)
        m["fig7_fall_gap"] = f2 - f1 if f1 is not None and f2 is not None else None
    for st in r["stages"]:
        name = STAGE_NAMES.get(st["constraint"], st["constraint"])
        m[f"epochs_{name}"] = st["epochs"] if st["G"] else None
        if "tries" in st:
            m[f"tries_{name}"] = st["tries"]
    m["reach_tries"] = (m.get("tries_hand_eye") or 0) + (m.get("tries_near_body") or 0)
    m["near_body_train_samples"] = run.config["learner"]["near_body"]["train_samples"]
    c = r["comparison"]
    if c.get("developmental"):
        # Fig. 9 within one run: the same near-body pool, the same number of epochs, R1 trained
        # developmentally (hand-eye first) against R1 trained directly from scratch.
        m["fig9_developmental_final"] = c["developmental"][-1]
        m["fig9_direct_final"] = c["direct"][-1]
        m["fig9_gap_final"] = c["developmental"][-1] - c["direct"][-1]
        gaps = np.subtract(c["developmental"], c["direct"])
        m["fig9_gap_mean"] = float(np.mean(gaps))
        # The paper: developmental lower "in the first 2,000 epochs", then "a close error value".
        m["fig9_gap_first_2000"] = float(np.mean(gaps[:FIG9_EPOCHS]))
        m["fig9_gap_after_2000"] = float(gaps[-1]) if len(gaps) > FIG9_EPOCHS else None
        m["fig9_epochs"] = len(gaps)
    # LCAS: the largest |G(i) - G(i - psi)| at any epoch where Sat(i) is evaluated, over every stage.
    # Against eps it says whether eps could bind at all.
    psi = run.config["learner"].get("lcas", {}).get("psi", 10)
    changes = [abs(st["G"][i - 1] - st["G"][i - 1 - psi]) for st in r["stages"]
               for i in range(2 * psi, len(st["G"]) + 1, psi)]
    m["lcas_largest_G_change"] = max(changes) if changes else None
    for name, ev in (r["evaluation"] or {}).items():  # a replay has none
        m[f"grasp_{name}"] = ev["success_rate"]
    m["wall_s"] = r["wall_s"]
    m["cpu_s"] = r.get("cpu_s")
    return m


def fig10_metrics(run: Run) -> dict[str, float | None]:
    """Fig. 10 within one run: how often a near-body test sample's error is above 0.1 when at least
    two of j1-j3 lie near an end of the range the run's pool covers (within NEAR_EXTREME of it), and
    when fewer do; {} for a run without its pool."""
    try:
        pool = run.near_body_pool()
        Y, err = run.near_body_test(pool)
        outputs = np.array(pool.outputs)[:, :3]
    except (OSError, KeyError, ValueError):
        return {}
    if len(Y) != len(err) or not len(Y):
        return {}
    lo, hi = outputs.min(axis=0), outputs.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    near = (np.minimum(Y[:, :3] - lo, hi - Y[:, :3]) / span < NEAR_EXTREME).sum(axis=1) >= 2
    high = err > SUCCESS_ERROR
    rate_near = float(high[near].mean()) if near.any() else None
    rate_else = float(high[~near].mean()) if (~near).any() else None
    return {"fig10_high_error_rate_two_near": rate_near, "fig10_high_error_rate_else": rate_else,
            "fig10_rate_gap": rate_near - rate_else if rate_near is not None and rate_else is not None else None,
            "fig10_high_error_with_two_near": float(near[high].mean()) if high.any() else None,
            "fig10_high_error_samples": int(high.sum()), "fig10_test_samples": len(err)}


def stats(values: list) -> dict:
    v = [float(x) for x in values if x is not None and math.isfinite(float(x))]
    if not v:
        return {"mean": None, "std": None, "n": 0}
    return {"mean": float(np.mean(v)), "std": float(np.std(v, ddof=1)) if len(v) > 1 else 0.0, "n": len(v)}


def load_runs(root: Path) -> tuple[list[Run], dict | None, dict[str, str]]:
    """The finished runs under ``root`` (an experiment folder, or any folder of run folders), the
    experiment's metadata if any, and the failures it recorded. A file not as devlearn writes it is
    a one-line UsageError naming it."""
    meta = read_meta(root)
    overrides = {j["id"]: j["overrides"] for j in meta["runs"]} if meta else {}
    failures = {k: a["error"] for k, a in read_attempts(root).items() if a["result"] == "failed"}
    runs = []
    for report in sorted(root.rglob(REPORT_FILE)):
        folder = report.parent
        if not report.is_file() or not (folder / "config.json").is_file():
            continue
        run = Run(folder.name, folder, read_object(report), read_object(folder / "config.json"),
                  overrides.get(folder.name, {}))
        if "replay" in run.report and not (meta and meta.get("replay_of")):
            continue  # a run's replay (RUN/replays/...) is not one of its experiment's runs
        _check_run(run, report)
        runs.append(run)
    failures = {k: v for k, v in failures.items() if k not in {r.id for r in runs}}
    return runs, meta, failures


def _check_run(run: Run, report: Path) -> None:
    """Read every number the report and its figures take from a run, so that a report.json or
    config.json cut short or edited fails here, in one line naming it, and not in a figure."""
    try:
        if not isinstance(run.curriculum, str) or not isinstance(run.report.get("profile"), str | None):
            raise TypeError("curriculum and profile must be text")
        metrics = run_metrics(run)
        c = run.report["comparison"]
        curves = [run.report["stages"][-1]["G"], run.report["networks"]["R2"]["per_sample_error"]]
        if c.get("developmental"):
            curves += [c["developmental"], c["direct"]]
            float(c.get("lifted_at_epoch") or 0)
        for curve in curves:
            np.asarray(curve, dtype=float)
        int(run.report.get("seed", 0))
        int(run.config["learner"]["near_body"]["test_samples"])
        int(run.config["learner"]["near_body"].get("validation_samples", 0))
        for v in metrics.values():
            if v is not None:
                float(v)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, StopIteration) as e:
        what = f"no {e}" if isinstance(e, KeyError) else str(e).splitlines()[0] if str(e) else type(e).__name__
        raise UsageError(f"{report}: not a run report as devlearn writes it ({what})") from None


def group_key(run: Run) -> tuple:
    return run.curriculum, run.report.get("profile"), json.dumps(run.overrides, sort_keys=True)


def groups(runs: list[Run]) -> list[dict]:
    by: dict[tuple, list[Run]] = {}
    for run in runs:
        by.setdefault(group_key(run), []).append(run)
    out = []
    for (curriculum, profile, overrides), members in sorted(by.items(), key=lambda kv: (kv[0][2], kv[0][0])):
        per_run = [run_metrics(r) for r in members]
        names = list(dict.fromkeys(k for m in per_run for k in m))
        out.append({"curriculum": curriculum, "profile": profile, "overrides": json.loads(overrides),
                    "n": len(members), "runs": [r.id for r in members],
                    "metrics": {k: stats([m.get(k) for m in per_run]) for k in names},
                    "_runs": members})
    return out


# -- the paper's claims ------------------------------------------------------------------------------
# metric -> (the paper's value, its claim, how ours is tested): ("below", level) is a one-sample
# t-test of the runs' values against the level, ("about", margin) two one-sided tests that they lie
# within ±margin of the paper's value, None the value alone (shown beside ours, not a claim).
# The numbers are from section 4.
TRAIN_ABOUT = 0.01  # "about 0.06": within ±0.01, the paper's neighbouring figures 0.05 and 0.07
PAPER_VALUES = {
    "near_body_test_error": (0.07, "Fig. 5: R1's near-body test error is below 0.1, the paper's line of a "
                                   "successful grasp", ("below", SUCCESS_ERROR)),
    "hand_eye_final_error": (HAND_EYE_LEARNED, "Fig. 4: hand-eye R1 is learned (its error ends below 0.05)",
                             ("below", HAND_EYE_LEARNED)),
    f"hand_eye_epochs_below_{HAND_EYE_LEARNED}": (500, "", None),
    "near_body_final_train_error": (0.06, "Fig. 4: R1's near-body training error converges to about 0.06",
                                    ("about", TRAIN_ABOUT)),
}
PAPER_SAYS = {"near_body_test_error": "about 0.07 on 512 test samples, below the 0.1 of a success",
              "hand_eye_final_error": "below 0.05 after about 500 epochs",
              "near_body_final_train_error": "training error converges to about 0.06"}
FIG9_EPOCHS = 2000  # the paper: "in the first 2,000 epochs" developmental is lower, "after" the two are close
# "Close" is an equivalence claim: the final gap within this margin (a tenth of the 0.05 the paper
# calls learned), shown by two one-sided tests.
FIG9_CLOSE = 0.005
FIG7_EPOCHS = 10  # Fig. 7's "falls faster": the relative fall over the first psi epochs
NEAR_EXTREME = 0.1  # Fig. 10: a joint within this fraction of its sampled range of either end


def claims(group_list: list[dict]) -> list[dict]:
    """Fig. 9's claim (developmental learns faster than direct), in epochs and in samples, and Fig. 4's
    after the release, per profile and overrides. Each carries the groups' mean, std and n, the
    effect, its 95 % interval, the test and its p, and ``holds``: yes | no | undecided
    (devlearn.experiments.significance)."""
    out = []
    by_setting: dict[str, dict[str, dict]] = {}
    for g in group_list:
        by_setting.setdefault(json.dumps([g["profile"], g["overrides"]], sort_keys=True), {})[g["curriculum"]] = g
    for setting, pair in by_setting.items():
        profile, overrides = json.loads(setting)
        # A report may name no profile (load_runs accepts null): the setting still gets a name.
        where = (profile if profile is not None else "(no profile)") + "".join(
            f", {k} = {v}" for k, v in overrides.items())
        dev, direct = pair.get("developmental"), pair.get("direct")

        def per_run(group: dict, key: str) -> list:
            return [run_metrics(r).get(key) for r in group["_runs"]]

        if dev:
            first = significance.against_zero(per_run(dev, "fig9_gap_first_2000"))
            out.append({"claim": "Fig. 9 over the first 2,000 epochs: developmental R1's error is below R1 trained "
                                 "directly on the same near-body samples (mean gap per epoch)",
                        "setting": where, "paper": "developmental below direct in the first 2,000 epochs",
                        "ours": f"gap {_fmt(dev['metrics'].get('fig9_gap_first_2000', stats([])))}",
                        "n": first["groups"]["runs"]["n"], **first})
            late = per_run(dev, "fig9_gap_after_2000")
            if any(v is not None for v in late):
                close = significance.equivalence(late, FIG9_CLOSE)
                out.append({"claim": f"Fig. 9 after 2,000 epochs: the two end close (final gap within "
                                     f"±{FIG9_CLOSE:g})", "setting": where,
                            "paper": "after 2,000 epochs the two achieve a close error value",
                            "ours": f"gap {_fmt(dev['metrics'].get('fig9_gap_after_2000', stats([])))} at "
                                    f"{_fmt(dev['metrics']['fig9_epochs'], 0)} epochs",
                            "n": close["groups"]["runs"]["n"], **close})
            gap = significance.against_zero(per_run(dev, "fig9_gap_final"))
            out.append({"claim": "Fig. 9 in epochs: after as many epochs, developmental R1's error is below R1 "
                                 "trained directly on the same near-body samples",
                        "setting": where, "paper": "developmental below direct over the first 2,000 epochs",
                        "ours": f"gap {_fmt(dev['metrics'].get('fig9_gap_final', stats([])))} "
                                "(developmental - direct)",
                        "n": gap["groups"]["runs"]["n"], **gap})
        if dev and direct:
            e_dev, e_dir = dev["metrics"]["near_body_test_error"], direct["metrics"]["near_body_test_error"]
            error = significance.difference(per_run(dev, "near_body_test_error"),
                                            per_run(direct, "near_body_test_error"), ("developmental", "direct"))
            out.append({"claim": "Fig. 4 after the release: the developmental curriculum's near-body R1 ends below "
                                 "the direct curriculum's (test error)",
                        "setting": where, "paper": "error after the rise still lower than direct learning",
                        "ours": f"{_fmt(e_dev)} against {_fmt(e_dir)}", "n": min(e_dev["n"], e_dir["n"]), **error})
            t_dev, t_dir = dev["metrics"]["reach_tries"], direct["metrics"]["reach_tries"]
            tries = significance.difference(per_run(dev, "reach_tries"), per_run(direct, "reach_tries"),
                                            ("developmental", "direct"))
            # Better for its tries: lower error without significantly more tries; against it: higher
            # error, or more tries for an error not significantly lower.
            holds = ("yes" if error["holds"] == "yes" and tries["holds"] != "no" else
                     "no" if error["holds"] == "no" or (tries["holds"] == "no" and error["holds"] != "yes") else
                     "undecided")
            out.append({"claim": "Fig. 9 in samples: the developmental curriculum's R1 is better for the arm "
                                 "tries it used (hand-eye + near-body) than the direct curriculum's",
                        "setting": where, "paper": "not measured (epochs only)",
                        "ours": f"error {_fmt(e_dev)} with {_fmt(t_dev, 0)} tries against {_fmt(e_dir)} with "
                                f"{_fmt(t_dir, 0)} tries",
                        "n": min(e_dev["n"], e_dir["n"]), **error, "tries": tries, "holds": holds})
    for g in group_list:  # the claims of one curriculum's runs
        where = (g["profile"] if g["profile"] is not None else "(no profile)") + "".join(
            f", {k} = {v}" for k, v in g["overrides"].items()) + f", {g['curriculum']}"
        ms = [run_metrics(r) for r in g["_runs"]]
        out += _paper_value_claims(ms, where)
        f10 = [fig10_metrics(r) for r in g["_runs"]]
        # Fig. 10 is undecidable where there are (almost) no large errors: say how many there are.
        high, tested = (sum(f.get(k, 0) for f in f10) for k in ("fig10_high_error_samples", "fig10_test_samples"))
        for claim, paper, values, note in (
                ("Fig. 7: R2's error starts above R1's (first epoch of each network)",
                 "R2 starts higher than R1", [m.get("fig7_start_gap") for m in ms], ""),
                (f"Fig. 7: R2's error falls faster than R1's (relative fall over the first {FIG7_EPOCHS} epochs)",
                 "R2 falls faster than R1", [m.get("fig7_fall_gap") for m in ms], ""),
                ("Fig. 10: near-body test samples with at least two of j1-j3 near an end of their range have "
                 "errors above 0.1 more often than the others", "large errors where at least two joints are near "
                 "the extremum", [f.get("fig10_rate_gap") for f in f10],
                 f" (rate gap; {high} of {tested} test samples above 0.1 over the runs)")):
            result = significance.against_zero(values, paper_sign=+1)
            out.append({"claim": claim, "setting": where, "paper": paper,
                        "ours": _fmt(result["groups"]["runs"]) + note, "n": result["groups"]["runs"]["n"], **result})
    return out


def _paper_value_claims(ms: list[dict], where: str) -> list[dict]:
    """The claims of PAPER_VALUES that have a test, over one group's runs (none where the metric does
    not apply: hand-eye in a direct run)."""
    out = []
    for metric, (value, claim, test) in PAPER_VALUES.items():
        values = significance.clean([m.get(metric) for m in ms])
        if test is None or not values:
            continue
        kind, level = test
        result = (significance.against_value(values, level, paper_sign=-1) if kind == "below"
                  else significance.equivalence(values, level, centre=value))
        out.append({"claim": claim, "setting": where, "paper": PAPER_SAYS[metric],
                    "ours": _fmt(result["groups"]["runs"]), "n": len(values), **result})
    return out


def _fmt(s: dict, digits: int = 4) -> str:
    if s["mean"] is None:
        return "-"
    return f"{s['mean']:.{digits}f} ± {s['std'] or 0:.{digits}f} [{s['n']}]"
