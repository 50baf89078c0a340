"""The learner's parameters: typed, frozen, validated, loaded from a profile TOML.

The defaults of these dataclasses are the ``default`` profile, each value with its reason beside it:
this project measured them to work best. A profile file says only what it changes
(``config/profiles/quick.toml``, ``paper.toml``; ``default.toml`` changes nothing), optionally on
top of another profile (``extends = "quick"``). ``--profile`` takes a shipped name or a TOML path.
Angles are in radians; "normalised" means scaled to [0, 1].
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args, get_origin, get_type_hints

from devlearn_config import shipped

from robot_hal import ConfigError, JointSpec, configfile
from robot_hal.configfile import bounds

PROFILES_DIR = shipped("profiles")
DEFAULT_NAME = "default"
HSV_MAX = (179, 255, 255)  # OpenCV's 8-bit HSV
# A profile's name becomes part of a run folder's name: a plain name, no path.
PROFILE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


@dataclass(frozen=True)
class LcasConfig:
    # Equation 1: Sat(i) is evaluated every psi epochs (paper: 10, 0.5, 0.02).
    psi: int = field(default=10, metadata=bounds(ge=1))
    eps: float = field(default=0.5, metadata=bounds(gt=0))
    phi: float = field(default=0.02, metadata=bounds(gt=0))
    # A stage that has not saturated after this many epochs ends unsaturated (and says so).
    max_epochs: int = field(default=400, metadata=bounds(ge=1))


APPEARANCES = ("learned", "window")


@dataclass(frozen=True)
class VisionConfig:
    # "learned": the robot learns its toy's colour when the first toy is put in its hand, and adapts
    # it at every fixation (devlearn.perception.appearance); "window": the HSV box below, fixed.
    appearance: str = "learned"
    # How far one fixation pulls the learned colour toward what the toy looks like now.
    adapt_rate: float = field(default=0.05, metadata=bounds(ge=0.0, le=1.0))
    # OpenCV HSV box (H is 0-179) of the toy colour, used only with appearance = "window".
    hsv_low: tuple[int, int, int] = (20, 100, 100)
    hsv_high: tuple[int, int, int] = (35, 255, 255)
    # The visual workspace: the ranges of P = (pan, tilt, disparity) mapped to [0, 1]. Disparity is
    # in focal lengths (= baseline / depth). Values outside are allowed; the ranges only scale.
    pan_range: tuple[float, float] = (-0.6, 0.6)
    tilt_range: tuple[float, float] = (-1.1, -0.1)
    disparity_range: tuple[float, float] = (0.03, 0.15)
    # Looking for a toy not in view, the head scans the visual workspace in this grid of tilt rows
    # and pan columns: coarse enough to be quick, fine enough that the toy lands in one eye's view.
    scan_tilts: int = field(default=4, metadata=bounds(ge=1))
    scan_pans: int = field(default=5, metadata=bounds(ge=1))

    def __post_init__(self) -> None:
        if self.appearance not in APPEARANCES:
            raise ValueError(f"appearance: {self.appearance!r} is not one of {', '.join(APPEARANCES)}")
        for name, top in (("hsv_low", HSV_MAX), ("hsv_high", HSV_MAX)):
            if not all(0 <= v <= m for v, m in zip(getattr(self, name), top, strict=True)):
                raise ValueError(f"{name}: {getattr(self, name)} outside 0..{top}")
        if not all(lo <= hi for lo, hi in zip(self.hsv_low, self.hsv_high, strict=True)):
            raise ValueError(f"hsv_low {self.hsv_low} must not exceed hsv_high {self.hsv_high}")
        for name in ("pan_range", "tilt_range", "disparity_range"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"{name}: low {lo} must be below high {hi}")


@dataclass(frozen=True)
class FixationConfig:
    # Resolutions the visual-resolution constraint is lifted through, lowest first; the last must be
    # native. Not lower than 40x30: the toy is ~1 px wide at 20x15.
    levels: tuple[tuple[int, int], ...] = ((40, 30), (80, 60), (160, 120))
    # Before any look: how much repeated looks are expected to jitter (image widths), and how many
    # looks' worth of weight that expectation has against the jitter actually measured. A colour
    # blob's centroid in a noisy camera jitters by 0.0002-0.0006 image widths (measured in the sim,
    # 40x30 to 160x120), so the prior is a few times that and soon outweighed.
    prior_jitter: float = field(default=0.002, metadata=bounds(gt=0))
    prior_looks: float = field(default=1.0, metadata=bounds(gt=0))

    def __post_init__(self) -> None:
        for (w0, h0), (w1, h1) in zip(self.levels, self.levels[1:], strict=False):
            if not (w0 < w1 and h0 < h1):
                raise ValueError(f"levels: {w0}x{h0} then {w1}x{h1}: sizes must increase")
        for w, h in self.levels:
            if w < 1 or h < 1:
                raise ValueError(f"levels: {w}x{h}: sizes must be positive")


@dataclass(frozen=True)
class SaccadeConfig:
    trials_per_epoch: int = field(default=2, metadata=bounds(ge=1))
    # Std of the random eye moves (rad) that teach the retinal-offset -> eye-move mapping.
    babble_std: float = field(default=0.12, metadata=bounds(gt=0))
    # Head poses the trials start from, as offsets from home (rad).
    start_spread: float = field(default=0.25, metadata=bounds(ge=0))
    # Initial covariance of the saccade model's recursive least squares: how little it assumes.
    prior: float = field(default=100.0, metadata=bounds(gt=0))
    # Fixation is accepted when the mean retinal offset is below this (px at native resolution).
    tolerance_px: float = field(default=0.75, metadata=bounds(gt=0))
    max_steps: int = field(default=8, metadata=bounds(ge=1))
    # Eye moves end within this of their goal (rad; ~0.2 px at 160x120) before the next look.
    settle_rad: float = field(default=0.002, metadata=bounds(gt=0))
    # An eye move not settled by then (s) is looked through anyway: the next saccade corrects it.
    settle_timeout_s: float = field(default=2.0, metadata=bounds(gt=0))


@dataclass(frozen=True)
class TrackingConfig:
    """The Kalman filter that carries the toy's retinal position through each fixation's eye moves
    (devlearn.perception.tracking). Off (the default), every look stands alone: with the filter on the quick
    profile saturated every stage on 7 of 10 seeds, with it off on 10 of 10 (noisy cameras both
    times; docs/results/tracking-default.md and docs/decisions.md)."""

    enabled: bool = False
    # A move's predicted retinal shift is trusted to this fraction of its size, plus a floor (native
    # px): the saccade model is learned, and a move may end short of its goal.
    shift_error: float = field(default=0.2, metadata=bounds(ge=0, le=2))
    shift_floor_px: float = field(default=0.5, metadata=bounds(gt=0))
    # A detection further from the prediction than this (standard deviations) is rejected.
    gate_sigma: float = field(default=4.0, metadata=bounds(gt=0))
    # Looks in a row in which neither eye finds the toy that the prediction may bridge.
    max_coast: int = field(default=2, metadata=bounds(ge=0))
    # One look's offset is at least this uncertain (native px), whatever stage 1 measured: the
    # measured jitter leaves out biases that repeated looks share.
    measurement_floor_px: float = field(default=0.1, metadata=bounds(gt=0))


@dataclass(frozen=True)
class RbfConfig:
    # Paper: centres = 2 x input dimensions, width sqrt(5). R1's defaults (R2's are LearnerConfig.r2):
    # the near-body toys fill a thin slab of the visual space, which a width of 0.3 blurs (test error
    # 0.027 against 0.022 at 0.15).
    centres: int = field(default=40, metadata=bounds(ge=1))
    width: float = field(default=0.15, metadata=bounds(gt=0))
    learning_rate: float = field(default=0.5, metadata=bounds(gt=0))
    momentum: float = field(default=0.0, metadata=bounds(ge=0, lt=1))
    # "cg" (conjugate-gradient back-propagation, devlearn/learning/rbf.py says why) is full-batch and
    # sets its own step: learning_rate, momentum and lr_scale then do not apply, and batch_size must be 0.
    optimizer: Literal["gd", "adam", "cg"] = "cg"
    lr_scale: Literal["none", "lipschitz"] = "none"
    # Samples per gradient step; 0 = one full-batch step per epoch.
    batch_size: int = field(default=0, metadata=bounds(ge=0))

    def __post_init__(self) -> None:
        if self.optimizer == "cg" and self.batch_size:
            raise ValueError(f"optimizer 'cg' takes full batches: batch_size must be 0, got {self.batch_size}")


@dataclass(frozen=True)
class BabbleConfig:
    """Motor babbling with a toy in the gripper, for one of the two simple-game stages."""

    train_samples: int = field(default=600, metadata=bounds(ge=4))
    # Held out, disjoint: the validation samples give G (what LCAS and the saturation decide on); the
    # test samples give the reported test error and are never used for a decision.
    validation_samples: int = field(default=100, metadata=bounds(ge=2))
    test_samples: int = field(default=200, metadata=bounds(ge=2))
    # Joint ranges (rad) the babbling draws from uniformly: the "arm movement range" constraint.
    ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    # Each babble is the most novel of this many uniform draws (farthest from the pool's samples), so
    # babbling fills where the pool is thin, its edges included; 1 is plain random babbling.
    candidates: int = field(default=1, metadata=bounds(ge=1, le=100))

    def __post_init__(self) -> None:
        for joint, (lo, hi) in self.ranges.items():
            if not lo < hi:
                raise ValueError(f"ranges.{joint}: low {lo} must be below high {hi}")


@dataclass(frozen=True)
class GraspConfig:
    # Pre-grasp: the arm first goes this much higher in elbow angle (rad), then down onto the toy.
    approach_elbow: float = -0.3
    # Gripper value that is wide open, and the lift (elbow change, rad) after closing.
    open_gripper: float = 1.0
    lift_elbow: float = -0.4
    # Putting a toy down, the wrist folds toward the floor with this fraction of its torque: it stops
    # where the toy meets the floor instead of pushing the robot away, and that stop is the floor.
    floor_effort: float = field(default=0.1, metadata=bounds(gt=0, le=1))
    # Letting go of a toy on the floor, the grip first loosens by this much and waits this long.
    loosen: float = field(default=0.06, metadata=bounds(ge=0))
    settle_s: float = field(default=0.6, metadata=bounds(ge=0))
    # Leaving or approaching a toy on the floor, the hand moves this far (rad) in elbow and back in
    # wrist at once: its pitch stays, so it rises almost straight up instead of sweeping the toy.
    retreat: float = field(default=0.3, metadata=bounds(ge=0))
    # A grasp counts when touch holds after the lift; the sim oracle also checks the toy rose this high.
    min_lift: float = field(default=0.05, metadata=bounds(gt=0))


@dataclass(frozen=True)
class MobileConfig:
    train_walks: int = field(default=150, metadata=bounds(ge=4))
    validation_walks: int = field(default=30, metadata=bounds(ge=2))  # as BabbleConfig's validation
    test_walks: int = field(default=40, metadata=bounds(ge=2))
    # D: most steps one random walk may take (paper: 7).
    max_steps: int = field(default=7, metadata=bounds(ge=1))
    # One random step: mean wheel turn forward and the spread of each wheel around it (rad).
    step_forward: tuple[float, float] = (1.0, 4.0)
    step_turn: float = field(default=1.2, metadata=bounds(ge=0))
    # Approach iterations with R2 before giving up on a toy.
    approach_iterations: int = field(default=4, metadata=bounds(ge=1))
    # After the approach the arm clears the view and the eyes fixate again, which can show the toy
    # just outside reach (an arm beside it had shifted its disparity): this many more approaches then.
    final_approaches: int = field(default=1, metadata=bounds(ge=0))
    # A toy is "in reach" when its visual position lies this close (normalised) to a near-body sample.
    reach_radius: float = field(default=0.04, metadata=bounds(gt=0))


@dataclass(frozen=True)
class ClosedLoopConfig:
    """The grasp and the approach with the loop closed on the hand marker (``devlearn evaluate
    --loop closed``, docs/learner.md). Not a profile table: learning never uses it, so it is how the
    installed version plays a finished run, changed by ``evaluate --set closed_loop.KEY=VALUE``."""

    # Near-body poses revisited without a toy, to learn where the marker appears at a right grasp.
    calibration_poses: int = field(default=40, metadata=bounds(ge=12, le=200))
    # Corrections of the arm from what the eyes see: at the pose above the toy, then at the grasp pose.
    corrections_above: int = field(default=3, metadata=bounds(ge=0, le=10))
    corrections_grasp: int = field(default=1, metadata=bounds(ge=0, le=10))
    # A correction is made only when the marker is more than this many standard errors from its goal.
    gate: float = field(default=3.0, metadata=bounds(gt=0, le=20))
    # No joint goes further from R1's answer than this many times R1's rms error at the revisited poses.
    trust: float = field(default=4.0, metadata=bounds(gt=0, le=10))
    # Largest joint change of one correction (rad): a bad look cannot swing the arm.
    max_correction: float = field(default=0.25, metadata=bounds(gt=0, le=1.0))
    # The closed approach: drives of at most drive_step (rad of wheel turn, 12 cm of floor at the
    # sim's wheels) each, the eyes looking after every one, before the toy must be in reach.
    approach_drives: int = field(default=12, metadata=bounds(ge=1, le=100))
    drive_step: float = field(default=3.0, metadata=bounds(gt=0, le=50))


@dataclass(frozen=True)
class EvaluationConfig:
    near_body_trials: int = field(default=100, metadata=bounds(ge=1))
    mobile_trials: int = field(default=100, metadata=bounds(ge=1))


@dataclass(frozen=True)
class RecordingConfig:
    # The .rrd keeps one stereo image pair in image_every (the detections every time): images are most
    # of a recording's size and of what recording costs (docs/recording.md has the figures).
    image_every: int = field(default=2, metadata=bounds(ge=1))


@dataclass(frozen=True)
class TimingConfig:
    """How long the learner waits for its body and for the caretaker (s, on the robot's clock)."""

    # An arm move not there by then has stalled or is blocked; the skill goes on from where it is.
    arm_move_s: float = field(default=3.0, metadata=bounds(gt=0))
    # Opening the hand, or closing it on a toy (a close on a toy stalls sooner than that).
    gripper_move_s: float = field(default=2.0, metadata=bounds(gt=0))
    # Loosening the grip before letting go of a toy on the floor: a small move.
    loosen_move_s: float = field(default=1.0, metadata=bounds(gt=0))
    # A toy the caretaker just put down rolls a little: let it rest before looking.
    toy_settle_s: float = field(default=0.2, metadata=bounds(ge=0))
    # The same at the start of an evaluation trial, after the robot went home.
    trial_settle_s: float = field(default=0.3, metadata=bounds(ge=0))
    # Fixation: how many placements the caretaker tries for a toy the eyes see from home.
    placement_tries: int = field(default=20, metadata=bounds(ge=1))
    # Saccade: head poses tried for a view of the toy before the caretaker places it anew.
    view_tries: int = field(default=8, metadata=bounds(ge=1))


@dataclass(frozen=True)
class LearnerConfig:
    profile: str
    lcas: LcasConfig = LcasConfig()
    vision: VisionConfig = VisionConfig()
    fixation: FixationConfig = FixationConfig()
    saccade: SaccadeConfig = SaccadeConfig()
    tracking: TrackingConfig = TrackingConfig()
    # Hand-eye: shoulder and elbow babble, the wrist fixed at wrist_fixed, a toy in the gripper.
    hand_eye: BabbleConfig = BabbleConfig(
        train_samples=500, test_samples=150, candidates=8,
        ranges={"shoulder": (-0.75, 0.75), "elbow": (-0.75, 0.15)})
    # Near-body: every arm joint free; the pool is re-collected by putting the toy down and picking it
    # up again. The wrist starts at the low end of its range and folds down, at most to the high end,
    # until the toy meets the floor. Below elbow -0.17 the held toy cannot reach the floor.
    near_body: BabbleConfig = BabbleConfig(
        train_samples=600, test_samples=200, candidates=8,
        ranges={"shoulder": (-0.75, 0.75), "elbow": (-0.16, 0.1), "wrist": (0.3, 1.9)})
    r1: RbfConfig = RbfConfig()
    r2: RbfConfig = RbfConfig(centres=30, width=0.3)
    grasp: GraspConfig = GraspConfig()
    mobile: MobileConfig = MobileConfig()
    evaluation: EvaluationConfig = EvaluationConfig()
    recording: RecordingConfig = RecordingConfig()
    timing: TimingConfig = TimingConfig()
    # Fixed wrist angle (rad) while the wrist/gripper constraint holds.
    wrist_fixed: float = 0.3

    def __post_init__(self) -> None:
        if not PROFILE_NAME.fullmatch(self.profile):
            raise ValueError(f"profile: {self.profile!r} is not a plain name (letters, digits, _ . -)")
        if not self.fixation.levels:
            raise ValueError("fixation.levels: need at least one resolution")
        if not math.isfinite(self.wrist_fixed):
            raise ValueError("wrist_fixed must be finite")
        # K-means needs at least as many training samples as centres.
        for net, pool, n in (("r1", "hand_eye", self.hand_eye.train_samples),
                             ("r1", "near_body", self.near_body.train_samples),
                             ("r2", "mobile", self.mobile.train_walks)):
            centres = getattr(self, net).centres
            if n < centres:
                raise ValueError(f"{net}.centres: {centres} centres need at least as many {pool} training samples "
                                 f"(got {n})")


def profile_path(profile: str, beside: Path | None = None) -> Path:
    """A profile name (quick, default, paper) or a path to a TOML file; a relative path is taken from
    the folder ``beside`` when given (an ``extends`` inside a profile file names its parent from
    where the file is, not from where devlearn was started)."""
    if profile.endswith(".toml") or "/" in profile:
        path = Path(profile)
        return beside / path if beside is not None and not path.is_absolute() else path
    path = PROFILES_DIR / f"{profile}.toml"
    if not path.exists():
        names = sorted(p.stem for p in PROFILES_DIR.glob("*.toml"))
        raise ConfigError(f"unknown profile {profile!r} (profiles: {', '.join(names)}, or a path to a .toml)")
    return path


def load_profile(profile: str, overrides: Mapping | None = None) -> LearnerConfig:
    """Load a profile, following ``extends`` chains, then apply ``overrides`` (plain data)."""
    path = profile_path(profile)
    data = configfile.read_toml(path)
    seen, current = {path.resolve()}, path
    while "extends" in data:
        parent = profile_path(str(data.pop("extends")), beside=current.parent)
        if parent.resolve() in seen:
            raise ConfigError(f"{path}: extends: a cycle through {parent}")
        seen.add(parent.resolve())
        data = configfile.merge(configfile.read_toml(parent), data)
        current = parent
    data.setdefault("profile", path.stem)
    if overrides:
        data = configfile.merge(data, overrides)
    # On top of the defaults, which are the default profile: a nested table keeps what it leaves out.
    defaults = configfile.to_plain(LearnerConfig(DEFAULT_NAME))
    return configfile.build(LearnerConfig, configfile.merge(defaults, data), source=str(path))


def check_fits_robot(cfg: LearnerConfig, arm: Mapping[str, JointSpec], native: tuple[int, int]) -> None:
    """The rules between a profile and the robot it will run on, checked before the robot moves:
    the resolution levels rise to the camera's native size (the last level is native), babbling
    ranges name arm joints and lie within their limits, the fixed wrist angle is reachable. Raises
    ValueError naming the key."""
    *_, last = cfg.fixation.levels
    if tuple(last) != tuple(native):
        raise ValueError(f"fixation.levels: the last level {last[0]}x{last[1]} must be the camera's native "
                         f"{native[0]}x{native[1]}")
    for section in ("hand_eye", "near_body"):
        for joint, (lo, hi) in getattr(cfg, section).ranges.items():
            spec = arm.get(joint)
            if spec is None:
                raise ValueError(f"{section}.ranges.{joint}: not an arm joint (arm joints: {', '.join(arm)})")
            if lo < spec.lower or hi > spec.upper:
                raise ValueError(f"{section}.ranges.{joint}: [{lo}, {hi}] outside the joint's limits "
                                 f"[{spec.lower}, {spec.upper}]")
    wrist = arm.get("wrist")
    if wrist is not None and not wrist.lower <= cfg.wrist_fixed <= wrist.upper:
        raise ValueError(f"wrist_fixed: {cfg.wrist_fixed} outside the wrist's limits [{wrist.lower}, {wrist.upper}]")


# -- one key at a time: --set KEY=VALUE and an experiment spec's [overrides] ----------------------
def profile_keys(tp: Any = None, prefix: str = "") -> list[str]:
    """Every dotted key a profile may set (``lcas.phi``, ``r1.centres``, ...)."""
    tp = LearnerConfig if tp is None else tp
    out = []
    for f in dataclasses.fields(tp):
        if f.name == "profile":
            continue
        hint = get_type_hints(tp)[f.name]
        out += profile_keys(hint, f"{prefix}{f.name}.") if dataclasses.is_dataclass(hint) else [prefix + f.name]
    return out


def profile_key_type(dotted: str) -> Any:
    """The declared type of a profile key (``lcas.phi`` -> float). An unknown key raises ValueError
    naming the closest valid keys; a key below a table of names (``hand_eye.ranges.elbow``) is allowed."""
    tp: Any = LearnerConfig
    walked: list[str] = []
    for part in dotted.split("."):
        walked.append(part)
        if dataclasses.is_dataclass(tp):
            if part not in {f.name for f in dataclasses.fields(tp)} - {"profile"}:
                close = difflib.get_close_matches(dotted, profile_keys(), n=3, cutoff=0.6)
                hint = f"did you mean {' or '.join(close)}?" if close else "see devlearn/runs/profile.py for the keys"
                raise ValueError(f"unknown profile key {'.'.join(walked)!r} ({hint})")
            tp = get_type_hints(tp)[part]
        elif get_origin(tp) in (dict, Mapping):
            tp = get_args(tp)[1]
        else:
            raise ValueError(f"{'.'.join(walked[:-1])!r} has no keys below it")
    if dataclasses.is_dataclass(tp):
        raise ValueError("names a whole table; set its keys one by one")
    return tp


def nest(dotted: Mapping[str, Any]) -> dict:
    """``{"lcas.phi": 0.03}`` -> ``{"lcas": {"phi": 0.03}}``, the shape a profile file has."""
    out: dict = {}
    for key, value in dotted.items():
        *parents, leaf = key.split(".")
        node = out
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


def parse_setting(text: str) -> tuple[str, Any]:
    """``--set KEY=VALUE``: the key checked against the profile's keys, the value read as a TOML value
    (``0.03``, ``true``, ``[1, 2]``, ``"gd"``) or, when it is not one, as a plain string (``gd``)."""
    key, value = _split(text)
    try:
        profile_key_type(key)
    except ValueError as e:
        raise ConfigError(f"--set {text}: {e}") from None
    return key, value


def _split(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` as the key and the value read as a TOML value, or else as a plain string."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"--set {text}: expected KEY=VALUE, e.g. --set lcas.phi=0.03")
    try:
        return key, tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        return key, raw.strip()


CLOSED_LOOP = "closed_loop."


def closed_loop_settings(settings: list[str]) -> tuple[ClosedLoopConfig, dict]:
    """The closed loop's settings with each ``--set closed_loop.KEY=VALUE`` of ``settings`` applied
    (validated as a profile's are), and those settings as ``{dotted key: value}``."""
    dotted = dict(_split(text) for text in settings)
    table = {key[len(CLOSED_LOOP):]: value for key, value in dotted.items()}
    return configfile.build(ClosedLoopConfig, table, source="--set", key="closed_loop"), dotted


def apply_settings(cfg: LearnerConfig, settings: list[str]) -> tuple[LearnerConfig, dict]:
    """``cfg`` with each ``--set KEY=VALUE`` applied in order (a later one wins), validated exactly
    as a profile file is; and the settings as ``{dotted key: value}``, for the run's config.json."""
    dotted = dict(parse_setting(s) for s in settings)
    return (with_settings(cfg, dotted, "--set") if dotted else cfg), dotted


def with_settings(cfg: LearnerConfig, dotted: Mapping[str, Any], source: str) -> LearnerConfig:
    """``cfg`` with ``{dotted key: value}`` applied, validated exactly as a profile file is."""
    return configfile.build(LearnerConfig, configfile.merge(configfile.to_plain(cfg), nest(dotted)), source=source)
