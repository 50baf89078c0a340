"""The bad-input corpus, generated: mutations x entry points. Each case is (id, setup) where
``setup(tmp)`` writes whatever files the case needs under ``tmp`` and returns the argv for
``devlearn.app.cli.main``. Every case must end with a non-zero exit, one line on stderr, no traceback,
and no file under ``tmp`` changed, added or removed by the command."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from robot_hal import configfile

ROOT = Path(__file__).resolve().parents[2]
SIM_TOML = ROOT / "config" / "sim.toml"
TINY = ROOT / "tests" / "e2e" / "tiny.toml"
Setup = Callable[[Path], list[str]]


# -- a minimal TOML writer (enough for our configs) -------------------------------------------------
def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def dump_toml(data: dict, prefix: str = "") -> str:
    scalars = [f"{k} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict) or not v]
    out = ([f"[{prefix}]"] if prefix and scalars else []) + scalars
    for k, v in data.items():
        if isinstance(v, dict) and v:
            out.append(dump_toml(v, f"{prefix}.{k}" if prefix else k))
    return "\n".join(out) + "\n"


def set_path(data: dict, dotted: str, value) -> dict:
    """A deep copy of ``data`` with ``dotted`` set to ``value`` (tables made on the way)."""
    data = json.loads(json.dumps(data))
    *parents, last = dotted.split(".")
    node = data
    for key in parents:
        node = node.setdefault(key, {})
    node[last] = value
    return data


# Values no number field accepts.
BAD_NUMBERS = {"1e300": 1e300, "-1e300": -1e300, "nan": math.nan, "inf": math.inf, "10**30": 10 ** 30,
               "text": "seven", "bool": True, "array": [1], "table": {"a": 1}}
HUGE_INT_TEXT = "1" * 5000  # more digits than Python converts
NESTED_JSON = b"[" * 100000 + b"]" * 100000


# -- profiles ----------------------------------------------------------------------------------------
PROFILE_NUMBERS = ["lcas.psi", "lcas.eps", "lcas.phi", "lcas.max_epochs", "fixation.prior_jitter",
                   "saccade.trials_per_epoch", "saccade.babble_std", "saccade.tolerance_px", "r1.centres",
                   "r1.width", "r1.learning_rate", "r2.momentum", "hand_eye.train_samples", "mobile.max_steps",
                   "mobile.reach_radius", "grasp.floor_effort", "evaluation.mobile_trials", "wrist_fixed"]
PROFILE_RULES = {
    "hsv_low_above_high": ("vision.hsv_low", [40, 100, 100]),
    "hsv_out_of_range": ("vision.hsv_high", [200, 255, 255]),
    "unknown_appearance": ("vision.appearance", "infrared"),
    "adapt_rate_above_one": ("vision.adapt_rate", 1.5),
    "empty_pan_range": ("vision.pan_range", [0.5, 0.5]),
    "reversed_tilt_range": ("vision.tilt_range", [-0.1, -1.1]),
    "zero_level": ("fixation.levels", [[0, 0], [160, 120]]),
    "decreasing_levels": ("fixation.levels", [[80, 60], [40, 30], [160, 120]]),
    "levels_short_of_native": ("fixation.levels", [[40, 30]]),
    "levels_beyond_native": ("fixation.levels", [[40, 30], [320, 240]]),
    "no_levels": ("fixation.levels", []),
    "unknown_joint_range": ("hand_eye.ranges", {"shoulder": [-0.5, 0.5], "knee": [0.0, 1.0]}),
    "range_beyond_limits": ("hand_eye.ranges", {"shoulder": [-5.0, 5.0]}),
    "reversed_range": ("near_body.ranges", {"wrist": [1.0, 0.5]}),
    "wrist_fixed_beyond_limit": ("wrist_fixed", 3.0),
    "profile_name_climbs": ("profile", "../../escape"),
    "profile_name_slash": ("profile", "a/b"),
    "unknown_key": ("lcas.speed", 3),
    "unknown_table": ("colour", {"a": 1}),
    "bad_optimizer": ("r1.optimizer", "sgd"),
    "cg_with_batches": ("r1", {"optimizer": "cg", "batch_size": 8}),
    "more_centres_than_samples": ("r1.centres", 500),
    "momentum_one": ("r1.momentum", 1.0),
    "extends_unknown": ("extends", "nosuch"),
    "extends_itself": ("extends", "SELF"),
}


def _profile_case(dotted: str, value) -> Setup:
    def setup(tmp: Path) -> list[str]:
        path = tmp / "bad-profile.toml"
        data = set_path({"extends": str(TINY)}, dotted, value)
        if data.get("extends") == "SELF":
            data["extends"] = str(path)
        path.write_text(dump_toml(data))
        return ["--profile", str(path), "--out", str(tmp / "out"), "--rerun", "off"]
    return setup


def _raw_profile(text: bytes) -> Setup:
    def setup(tmp: Path) -> list[str]:
        path = tmp / "raw.toml"
        path.write_bytes(text)
        return ["--profile", str(path), "--out", str(tmp / "out"), "--rerun", "off"]
    return setup


RAW_FILES = {
    "latin1": b'extends = "quick"\n# caf\xe9\n',
    "binary": bytes(range(256)),
    "utf16": '# x\nextends = "quick"\n'.encode("utf-16"),
    "nested_arrays": b"a = " + b"[" * 3000 + b"]" * 3000 + b"\n",
    "nested_tables": b"a = " + b"{b = " * 3000 + b"1" + b"}" * 3000 + b"\n",
    "huge_integer": b"[lcas]\npsi = " + HUGE_INT_TEXT.encode() + b"\n",
    "not_toml": b"extends = \n",
    "empty_key": b"= 3\n",
}


def profile_cases() -> dict[str, Setup]:
    cases = {f"profile-{key}={name}": _profile_case(key, v) for key in PROFILE_NUMBERS for name, v in
             BAD_NUMBERS.items() if not (key == "wrist_fixed" and name in ())}
    cases.update({f"profile-rule-{name}": _profile_case(*rule) for name, rule in PROFILE_RULES.items()})
    cases.update({f"profile-file-{name}": _raw_profile(text) for name, text in RAW_FILES.items()})
    return cases


# -- robot TOML ---------------------------------------------------------------------------------------
ROBOT_NUMBERS = {"1e300": 1e300, "nan": math.nan, "10**30": 10 ** 30, "text": "x", "-inf": -math.inf}
JOINTS = {"head": ("pan", "tilt"), "arm": ("shoulder", "elbow", "wrist", "gripper"), "wheels": ("m1", "m2")}
ROBOT_RULES = {
    "max_velocity_1e12": ("robot.arm.shoulder.max_velocity", 1e12),
    "max_step_zero": ("robot.arm.elbow.max_step", 0.0),
    "lower_above_upper": ("robot.head.pan.lower", 2.0),
    "home_outside": ("robot.arm.elbow.home", 1.5),
    "camera_width_zero": ("robot.camera.width", 0),
    "camera_fov_180": ("robot.camera.fov_deg", 180.0),
    "deadman_huge": ("robot.deadman_s", 100.0),
    "no_reach_region": ("robot.regions", {"beyond_reach": {"r_min": 0.5, "r_max": 1.0, "bearing_min": -0.3,
                                                           "bearing_max": 0.3}}),
    "unknown_robot_key": ("robot.colour", "red"),
    "unknown_sim_key": ("sim.gravity_x", 1.0),
    "extra_joint": ("robot.arm.thumb", {"lower": 0.0, "upper": 1.0, "max_step": 1.0, "max_velocity": 1.0}),
    "sim_timestep_text": ("sim.timestep", "fast"),
    "name_climbs": ("robot.name", "../../escape"),
    "name_absolute": ("robot.name", "/tmp/x"),
}


def _robot_case(dotted: str, value, entry: str) -> Setup:
    def setup(tmp: Path) -> list[str]:
        path = tmp / "bad-robot.toml"
        data = set_path(configfile.read_robot_toml(SIM_TOML), dotted, value)
        path.write_text(dump_toml(data))
        if entry == "check":
            return ["check", "--config", str(path)]
        return ["--config", str(path), "--profile", str(TINY), "--out", str(tmp / "out"), "--rerun", "off"]
    return setup


def robot_cases() -> dict[str, Setup]:
    cases: dict[str, Setup] = {}
    for group, joints in JOINTS.items():
        for joint in joints:
            for fld in ("lower", "upper", "max_step", "max_velocity"):
                for name, v in ROBOT_NUMBERS.items():
                    # Spread entry points over the table: every third case goes through `check`.
                    entry = "check" if len(cases) % 3 == 0 else "run"
                    cases[f"robot-{entry}-{group}.{joint}.{fld}={name}"] = _robot_case(
                        f"robot.{group}.{joint}.{fld}", v, entry)
    for name, (dotted, v) in ROBOT_RULES.items():
        for entry in ("run", "check"):
            cases[f"robot-{entry}-rule-{name}"] = _robot_case(dotted, v, entry)
    for name, text in RAW_FILES.items():
        def setup(tmp: Path, text=text) -> list[str]:
            (tmp / "raw.toml").write_bytes(text)
            return ["check", "--config", str(tmp / "raw.toml")]
        cases[f"robot-check-file-{name}"] = setup
    return cases


# -- servo calibration files (<robot>-servos.json, backends/serial/dynamixel/calibration.py) ---------------------
EMULATED_TOML = ROOT / "config" / "emulated.toml"
CALIBRATION = "devlearn-emulated-servos.json"  # the name `devlearn calibrate servos` gives it
CAL_JOINTS = ("pan", "tilt", "shoulder", "elbow", "wrist", "gripper", "m1", "m2")
CAL_KEYS = ("id", "sign", "zero_ticks", "min_ticks", "max_ticks")
# Values no key of an entry accepts (-1 is a sign, so not for sign).
CAL_VALUES = {"nan": math.nan, "inf": math.inf, "text": "seven", "fraction": 2048.5, "whole_float": 2048.0,
              "bool": True, "null": None, "array": [1], "object": {"a": 1}, "10**30": 10 ** 30, "-1": -1,
              "4096": 4096}
# Shape mutations of the written file: (how, the key the line must name).
CAL_RULES: dict[str, tuple[Callable[[dict], object], str]] = {
    "unknown_joint": (lambda d: d.update(knee=d["pan"]), "knee"),
    "unknown_key": (lambda d: d["wrist"].update(offset=3), "wrist.offset"),
    "name_key": (lambda d: d["tilt"].update(name="pan"), "tilt.name"),
    "entry_number": (lambda d: d.update(elbow=5), "elbow"),
    "entry_array": (lambda d: d.update(elbow=[1, 2]), "elbow"),
    "entry_text": (lambda d: d.update(elbow="2048"), "elbow"),
    "entry_null": (lambda d: d.update(elbow=None), "elbow"),
    "min_without_max": (lambda d: d["shoulder"].pop("max_ticks"), "shoulder.max_ticks"),
    "max_without_min": (lambda d: d["gripper"].pop("min_ticks"), "gripper.min_ticks"),
    "min_above_max": (lambda d: d["elbow"].update(min_ticks=3000, max_ticks=1000), "elbow"),
    "another_servos_id": (lambda d: d["pan"].update(id=d["tilt"]["id"]), "pan.id"),
    "sign_zero": (lambda d: d["m1"].update(sign=0), "m1"),
}
CAL_FILES = {  # the whole file: (bytes, what the line must name beside the file)
    "a_list": (b"[1, 2]", "(top level)"),
    "a_list_of_objects": (b'[{"pan": {"sign": 1}}]', "(top level)"),
    "a_number": (b"3", "(top level)"),
    "null": (b"null", "(top level)"),
    "a_string": (b'"pan"', "(top level)"),
    "duplicate_joint": (b'{"pan": {"sign": 1}, "pan": {"sign": -1}}', "duplicate key 'pan'"),
    "duplicate_key": (b'{"pan": {"sign": 1, "sign": -1}}', "duplicate key 'sign'"),
    "not_json": (b'{"pan": ', "not valid JSON"),
    "empty": (b"", "not valid JSON"),
    "latin1": (b'{"pan": {"sign": 1}} \xe9', "not UTF-8"),
    "nested": (NESTED_JSON, "nested too deeply"),
    "huge_integer": (b'{"pan": {"zero_ticks": ' + HUGE_INT_TEXT.encode() + b"}}", "not valid JSON"),
}


def _calibration_case(write: Callable[[Path], None], entry: str) -> Setup:
    """The emulated robot's config naming a calibration file beside it, which ``write`` makes."""
    def setup(tmp: Path) -> list[str]:
        config = tmp / "robot.toml"
        text = EMULATED_TOML.read_text()
        config.write_text(text.replace("[serial]\n", f'[serial]\ncalibration = "{CALIBRATION}"\n', 1))
        write(tmp / CALIBRATION)
        if entry == "check":
            return ["check", "--backend", "emulated", "--config", str(config)]
        return ["--backend", "emulated", "--config", str(config), "--profile", str(TINY), "--out", str(tmp / "out"),
                "--rerun", "off"]
    return setup


def _written_calibration(edit: Callable[[dict], object]) -> Callable[[Path], None]:
    """What the calibration tool writes for the emulated robot (its defaults), then ``edit``."""
    def write(path: Path) -> None:
        from backends.emulated import load_config
        from backends.serial import save_calibration, servo_calibration

        loaded = load_config(EMULATED_TOML)
        description, serial = loaded.description, loaded.serial
        save_calibration(path, servo_calibration(description, serial))
        data = json.loads(path.read_text())
        edit(data)  # in place
        path.write_text(json.dumps(data))  # NaN and Infinity as Python writes them
    return write


# Keys of the emulated robot's config that it cannot honour: refused at load, not ignored.
EMULATED_RULES: dict[str, tuple[Callable[[str], str], list[str]]] = {
    "serial_port": (lambda t: t.replace("[serial]\n", '[serial]\nport = "/dev/ttyUSB0"\n', 1), []),
    "can_with_servo_wheels": (lambda t: t + '\n[can]\ninterface = "virtual"\nchannel = "x"\n', []),
    "final_state_dot": (lambda t: t.replace("[emulator]\n", '[emulator]\nfinal_state = "."\n', 1), []),
    "final_state_folder": (lambda t: t.replace("[emulator]\n", '[emulator]\nfinal_state = "sub/"\n', 1), []),
    "final_state_no_folder": (lambda t: t.replace("[emulator]\n", '[emulator]\nfinal_state = "no/f.json"\n', 1),
                              []),
    "gui_without_twin": (lambda t: t.replace('world = "twin"', 'world = "none"', 1), ["--gui"]),
}


def _emulated_case(edit: Callable[[str], str], extra: list[str]) -> Setup:
    def setup(tmp: Path) -> list[str]:
        (tmp / "robot.toml").write_text(edit(EMULATED_TOML.read_text()))
        return ["check", "--backend", "emulated", "--config", str(tmp / "robot.toml"), *extra]
    return setup


def emulated_cases() -> dict[str, Setup]:
    return {f"emulated-check-rule-{name}": _emulated_case(*rule) for name, rule in EMULATED_RULES.items()}


def calibration_cases() -> dict[str, tuple[Setup, str]]:
    """Each case with the key its one line must name (beside the file)."""
    cases: dict[str, tuple[Setup, str]] = {}
    for key in CAL_KEYS:
        for name, value in CAL_VALUES.items():
            if key == "sign" and name == "-1":
                continue
            # Spread joints and entry points over the table.
            joint = CAL_JOINTS[len(cases) % len(CAL_JOINTS)]
            entry = "check" if len(cases) % 2 else "run"
            edit = _set_in(joint, key, value)
            cases[f"calibration-{entry}-{joint}.{key}={name}"] = (
                _calibration_case(_written_calibration(edit), entry), f"{joint}.{key}" if key != "sign" else joint)
    for name, (edit, key) in CAL_RULES.items():
        cases[f"calibration-rule-{name}"] = (_calibration_case(_written_calibration(edit), "check"), key)
    for name, (data, key) in CAL_FILES.items():
        cases[f"calibration-file-{name}"] = (_calibration_case(lambda path, data=data: path.write_bytes(data), "run"),
                                             key)
    return cases


def _set_in(joint: str, key: str, value):
    def edit(d):
        d[joint][key] = value
    return edit


# -- options ------------------------------------------------------------------------------------------
def _argv(*argv: str) -> Setup:
    def setup(tmp: Path) -> list[str]:
        return [a.replace("{tmp}", str(tmp)) for a in argv]
    return setup


def _with_files(files: dict[str, bytes], *argv: str) -> Setup:
    def setup(tmp: Path) -> list[str]:
        for rel, data in files.items():
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            (tmp / rel).write_bytes(data)
        return [a.replace("{tmp}", str(tmp)) for a in argv]
    return setup


RUN = ["--profile", str(TINY), "--rerun", "off"]


def option_cases() -> dict[str, Setup]:
    cases: dict[str, Setup] = {}
    for v in ("-1", "4294967296", "x", "1.5", "", "nan"):
        cases[f"run-seed={v}"] = _argv(*RUN, "--seed", v, "--out", "{tmp}/out")
        cases[f"evaluate-seed={v}"] = _argv("evaluate", "--run", "{tmp}/nothing", "--seed", v)
        cases[f"check-seed={v}"] = _argv("check", "--seed", v)
    for v in ("0", "-3", "x", "1000000000"):
        cases[f"evaluate-trials={v}"] = _argv("evaluate", "--run", "{tmp}/run", "--trials", v)
    for v in ("nosuch", "../nosuch", "{tmp}/missing.toml", "{tmp}"):
        cases[f"run-profile={v}"] = _argv("--profile", v, "--out", "{tmp}/out", "--rerun", "off")
    for v in ("moon", "", "SIM"):
        cases[f"run-backend={v}"] = _argv(*RUN, "--backend", v, "--out", "{tmp}/out")
        cases[f"check-backend={v}"] = _argv("check", "--backend", v)
    for v in (["sideways"], ["connect"], ["save", "x"], ["connect", "a", "b"], ["off", "off"]):
        cases[f"run-rerun={'_'.join(v)}"] = _argv(*RUN[:2], "--out", "{tmp}/out", "--rerun", *v)
    cases["run-curriculum=sideways"] = _argv(*RUN, "--curriculum", "sideways", "--out", "{tmp}/out")
    cases["run-unknown-option"] = _argv(*RUN, "--speed", "3")
    cases["run-config-missing"] = _argv(*RUN, "--config", "{tmp}/missing.toml", "--out", "{tmp}/out")
    cases["run-config-folder"] = _argv(*RUN, "--config", "{tmp}", "--out", "{tmp}/out")
    cases["check-config-missing"] = _argv("check", "--config", "{tmp}/missing.toml")
    # --out: a file, a path under a file, a folder of someone else's files, a folder holding a run.
    cases["out-is-a-file"] = _with_files({"afile": b"mine"}, *RUN, "--out", "{tmp}/afile")
    cases["out-under-a-file"] = _with_files({"afile": b"mine"}, *RUN, "--out", "{tmp}/afile/run")
    for name in ("R1.npz", "report.json", "notes.txt", ".hidden"):
        cases[f"out-foreign-{name}"] = _with_files({f"theirs/{name}": b"keep me"}, *RUN, "--out", "{tmp}/theirs")
    cases["out-holds-a-run"] = _with_files({"old/config.json": b"{}"}, *RUN, "--out", "{tmp}/old")
    # --resume with options that cannot change a run.
    cases["resume-with-config"] = _argv("--resume", "{tmp}/run", "--config", str(SIM_TOML))
    cases["resume-with-out"] = _argv("--resume", "{tmp}/run", "--out", "{tmp}/elsewhere")
    for v in ("{tmp}/missing", "{tmp}"):
        cases[f"resume-not-a-run={v}"] = _argv("--resume", v)
        cases[f"evaluate-not-a-run={v}"] = _argv("evaluate", "--run", v)
    # calibrate: number options of every kind of value argparse lets through.
    for v in ("nan", "inf", "-inf"):
        cases[f"calibrate-synthetic-fx={v}"] = _argv("calibrate", "synthetic", "--out", "{tmp}/c", f"--fx={v}")
        cases[f"calibrate-synthetic-k1={v}"] = _argv("calibrate", "synthetic", "--out", "{tmp}/c", f"--k1={v}")
        cases[f"calibrate-synthetic-baseline={v}"] = _argv("calibrate", "synthetic", "--out", "{tmp}/c",
                                                            f"--baseline={v}")
        cases[f"calibrate-stereo-timeout={v}"] = _argv("calibrate", "stereo", "--capture", "--out", "{tmp}/c",
                                                        f"--timeout={v}")
        cases[f"calibrate-stereo-alpha={v}"] = _argv("calibrate", "stereo", "--out", "{tmp}/c", f"--alpha={v}")
        cases[f"calibrate-stereo-square={v}"] = _argv("calibrate", "stereo", "--out", "{tmp}/c", f"--square={v}")
    cases["calibrate-unknown"] = _argv("calibrate", "teeth")
    cases["calibrate-synthetic-seed=-1"] = _argv("calibrate", "synthetic", "--out", "{tmp}/c", "--seed", "-1")
    return cases


# -- run folders -------------------------------------------------------------------------------------
def make_run_folder(run: Path, finished: bool = False) -> None:
    """A run folder as devlearn leaves it after stage 1 (or finished), made by the real code paths
    without playing a stage: config.json, and a checkpoint of the learner's state."""
    from devlearn.learning.curriculum import Curriculum, RunSpec
    from devlearn.recording.telemetry import NullSink
    from devlearn.runs.checkpoint import config_fingerprint, write_json_atomic
    from devlearn.runs.profile import load_profile
    from robot_hal import configfile, create_robot

    cfg = load_profile(str(TINY))
    spec = RunSpec("sim", 4, configfile.to_plain(cfg), configfile.read_toml(SIM_TOML))
    fp = config_fingerprint(spec.as_dict())
    run.mkdir(parents=True)
    write_json_atomic(run / "config.json", {**spec.as_dict(), "robot_config": str(SIM_TOML), "fingerprint": fp})
    robot = create_robot("sim", SIM_TOML, seed=4)
    cur = Curriculum(robot, cfg, spec, run, NullSink(), fp)
    results = [{"name": "visual_resolution", "ability": "fixation", "G": [0.1, 0.05], "epochs": 2,
                "saturated": True, "wall_s": 0.5, "samples": 2, "final_G": 0.05}]
    with robot:  # the whole world, as a run saves it
        world = robot.world_state()
    extra = {**cur.learner.state_dict(), "world": world, "counters": robot.counters.as_dict()}
    arrays = {"pool_hand_eye": {"inputs": np.zeros((4, 3)), "outputs": np.zeros((4, 4))}}
    cur.store.save(0, fp, results, arrays, extra)
    if finished:
        write_json_atomic(run / "report.json", {"finished": True})


def _edit_json(rel: str, edit: Callable[[dict], object], refingerprint: bool = False) -> Callable[[Path], None]:
    def apply(run: Path) -> None:
        data = json.loads((run / rel).read_text())
        edit(data)  # in place
        if refingerprint and isinstance(data, dict):
            from devlearn.learning.curriculum import RunSpec
            from devlearn.runs.checkpoint import config_fingerprint
            data["fingerprint"] = config_fingerprint(RunSpec.from_saved(data).as_dict())
        (run / rel).write_text(json.dumps(data))
    return apply


def _write(rel: str, data: bytes) -> Callable[[Path], None]:
    return lambda run: (run / rel).write_bytes(data)


def _npz(edit: Callable[[Path], None]) -> Callable[[Path], None]:
    """Replace the checkpoint's array file, then fix its checksum (a consistent tampering)."""
    def apply(run: Path) -> None:
        from devlearn.runs.checkpoint import _sha256
        manifest = json.loads((run / "checkpoint.json").read_text())
        entry = manifest["files"]["pool_hand_eye"]
        edit(run / entry["path"])
        entry["sha256"] = _sha256(run / entry["path"])
        (run / "checkpoint.json").write_text(json.dumps(manifest))
    return apply


def _set(key, value):
    def edit(d):
        d[key] = value
    return edit


def _del(key):
    def edit(d):
        del d[key]
    return edit


def _extra(key, value):
    def edit(d):
        d["extra"][key] = value
    return edit


def _save_npz(**arrays):
    def write(path: Path) -> None:
        with path.open("wb") as f:
            np.savez(f, **arrays)
    return write


FOLDER_MUTATIONS: dict[str, Callable[[Path], None]] = {
    "config-not-json": _write("config.json", b"{oops"),
    "config-latin1": _write("config.json", b'{"backend": "caf\xe9"}'),
    "config-nested": _write("config.json", NESTED_JSON),
    "config-huge-int": _write("config.json", b'{"seed": ' + HUGE_INT_TEXT.encode() + b"}"),
    "config-a-list": _write("config.json", b"[1, 2]"),
    "config-no-backend": _edit_json("config.json", _del("backend")),
    "config-backend-number": _edit_json("config.json", _set("backend", 5)),
    "config-seed-text": _edit_json("config.json", _set("seed", "four")),
    "config-seed-negative": _edit_json("config.json", _set("seed", -4), refingerprint=True),
    "config-learner-list": _edit_json("config.json", _set("learner", [1])),
    "config-robot-config-number": _edit_json("config.json", _set("robot_config", 5)),
    "config-curriculum-unknown": _edit_json("config.json", _set("curriculum", "sideways"), refingerprint=True),
    "config-edited-no-fingerprint": _edit_json("config.json", lambda d: d["learner"]["lcas"].update(psi=3)),
    "config-bad-learner-refingerprinted": _edit_json(
        "config.json", lambda d: d["learner"]["lcas"].update(psi=-3), refingerprint=True),
    "config-robot-file-elsewhere": _edit_json("config.json", _set("robot_config", "/nonexistent/robot.toml")),
    "checkpoint-not-json": _write("checkpoint.json", b"{oops"),
    "checkpoint-latin1": _write("checkpoint.json", b'{"x": "caf\xe9"}'),
    "checkpoint-nested": _write("checkpoint.json", NESTED_JSON),
    "checkpoint-other-format": _edit_json("checkpoint.json", _set("format", 99)),
    "checkpoint-stage-text": _edit_json("checkpoint.json", _set("stage", "one")),
    "checkpoint-stage-negative": _edit_json("checkpoint.json", _set("stage", -1)),
    "checkpoint-stage-beyond": _edit_json("checkpoint.json", _set("stage", 7)),
    "checkpoint-stage-without-results": _edit_json("checkpoint.json", _set("stage", 2)),
    "checkpoint-results-dict": _edit_json("checkpoint.json", _set("results", {"a": 1})),
    "checkpoint-results-numbers": _edit_json("checkpoint.json", _set("results", [1])),
    "checkpoint-result-missing-G": _edit_json("checkpoint.json", lambda d: d["results"][0].pop("G")),
    "checkpoint-files-list": _edit_json("checkpoint.json", _set("files", [1])),
    "checkpoint-file-climbs": _edit_json(
        "checkpoint.json", lambda d: d["files"]["pool_hand_eye"].update(path="../../etc/passwd")),
    "checkpoint-file-missing": _edit_json(
        "checkpoint.json", lambda d: d["files"]["pool_hand_eye"].update(path="ckpt/gone.npz")),
    "checkpoint-checksum": _edit_json(
        "checkpoint.json", lambda d: d["files"]["pool_hand_eye"].update(sha256="0" * 64)),
    "checkpoint-unknown-group": _edit_json(
        "checkpoint.json", lambda d: d["files"].update(weird=d["files"]["pool_hand_eye"])),
    "checkpoint-fingerprint-other": _edit_json("checkpoint.json", _set("fingerprint", "0" * 64)),
    "checkpoint-extra-list": _edit_json("checkpoint.json", _set("extra", [1])),
    "checkpoint-lifted-number": _edit_json("checkpoint.json", _extra("lifted", 5)),
    "checkpoint-lifted-unknown": _edit_json("checkpoint.json", _extra("lifted", ["nose"])),
    "checkpoint-saccade-none": _edit_json("checkpoint.json", _extra("saccade", None)),
    "checkpoint-rng-text": _edit_json("checkpoint.json", _extra("rng", "lucky")),
    "checkpoint-grasps-number": _edit_json("checkpoint.json", _extra("grasps", 3)),
    "checkpoint-world-rng-text": _edit_json("checkpoint.json", lambda d: d["extra"]["world"].update(rng="x")),
    "checkpoint-world-wheels": _edit_json("checkpoint.json", lambda d: d["extra"]["world"].update(wheels=[1.0])),
    "checkpoint-world-no-physics": _edit_json("checkpoint.json", lambda d: d["extra"]["world"].pop("physics")),
    "checkpoint-world-joints-text": _edit_json(
        "checkpoint.json", lambda d: d["extra"]["world"]["physics"].update(joints="bent")),
    "checkpoint-world-steps-text": _edit_json("checkpoint.json",
                                              lambda d: d["extra"]["world"].update(steps="many")),
    "npz-not-a-zip": _npz(lambda p: p.write_bytes(b"PK\x03\x04 not really a zip")),
    "npz-empty": _npz(lambda p: p.write_bytes(b"")),
    "npz-wrong-keys": _npz(_save_npz(x=np.zeros(3))),
    "npz-object-array": _npz(lambda p: p.write_bytes(b"\x93NUMPY\x01\x00v\x00{'descr': '|O', 'fortran_order': "
                                                     b"False, 'shape': (1,), }" + b" " * 60 + b"\n")),
    "npz-ragged-pool": _npz(_save_npz(inputs=np.zeros((4, 3)), outputs=np.zeros((2, 4)))),
}


def _folder_case(mutation: Callable[[Path], None], entry: str, finished: bool) -> Setup:
    def setup(tmp: Path) -> list[str]:
        run = tmp / "run"
        make_run_folder(run, finished=finished)
        mutation(run)
        if entry == "resume":
            return ["--resume", str(run), "--rerun", "off"]
        return ["evaluate", "--run", str(run), *(["--seed", "7"] if entry == "evaluate-s7" else [])]
    return setup


def folder_cases() -> dict[str, Setup]:
    cases = {}
    for name, mutation in FOLDER_MUTATIONS.items():
        cases[f"folder-resume-{name}"] = _folder_case(mutation, "resume", False)
        if name.startswith("config"):
            cases[f"folder-evaluate-{name}"] = _folder_case(mutation, "evaluate", False)
    # Untampered folders that still must be refused.
    cases["folder-resume-finished"] = _folder_case(lambda run: None, "resume", True)
    cases["folder-evaluate-unfinished"] = _folder_case(lambda run: None, "evaluate", False)
    cases["folder-evaluate-existing-evaluation"] = _folder_case(
        _write("evaluation-s7.json", b"{}"), "evaluate-s7", True)
    cases["folder-resume-robot-file-changed"] = _robot_file_changed
    cases["folder-resume-profile-file-changed"] = _profile_file_changed
    return cases


def _profile_file_changed(tmp: Path) -> list[str]:
    """--profile names the run's profile (same name), but the file says other values now."""
    make_run_folder(tmp / "run")
    (tmp / "tiny.toml").write_text(TINY.read_text().replace("max_epochs = 60", "max_epochs = 61"))
    return ["--resume", str(tmp / "run"), "--profile", str(tmp / "tiny.toml"), "--rerun", "off"]


def _robot_file_changed(tmp: Path) -> list[str]:
    run = tmp / "run"
    make_run_folder(run)
    robot = tmp / "robot.toml"
    robot.write_text(dump_toml(configfile.read_robot_toml(SIM_TOML)))
    data = json.loads((run / "config.json").read_text())
    data["robot_config"] = str(robot)
    (run / "config.json").write_text(json.dumps(data))
    robot.write_text(robot.read_text().replace("max_step = 0.6", "max_step = 0.5", 1))
    return ["--resume", str(run), "--rerun", "off"]


def all_cases() -> dict[str, Setup]:
    calibration = {name: setup for name, (setup, _) in calibration_cases().items()}
    return {**profile_cases(), **robot_cases(), **option_cases(), **folder_cases(), **emulated_cases(), **calibration}
