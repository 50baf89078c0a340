"""Every reader of a user's file, on files Hypothesis makes from a good one (a key replaced by any
value, removed, or one added; bytes cut, inserted or flipped): it accepts the file or raises the
project's own error (ConfigError, UsageError) in one line, never another exception, and it changes
no file."""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
import tomllib
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from devlearn.errors import UsageError
from robot_hal import ConfigError

from .corpus import EMULATED_TOML, SIM_TOML, dump_toml

# The same cases every run (derandomize): a case found by chance would otherwise fail a run of
# unrelated code. To explore, raise max_examples or drop derandomize locally.
SLOW = dict(deadline=None, database=None, derandomize=True,  # no .hypothesis folder in the worktree
            suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# -- values and mutations ------------------------------------------------------------------------------
KEYS = st.from_regex(r"[a-z_]{1,8}", fullmatch=True)
WORDS = st.sampled_from(["", ".", "..", "../../x", "/tmp/x", "quick", "developmental", "direct", "sim", "twin",
                         "none", "é", "a/b", "1e300"])
SCALARS = st.one_of(st.booleans(), st.integers(-2 ** 70, 2 ** 70), st.integers(-3, 5000),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8), WORDS)
TOML_VALUES = st.recursive(SCALARS, lambda c: st.lists(c, max_size=4) | st.dictionaries(KEYS, c, max_size=3),
                           max_leaves=6)
JSON_VALUES = st.recursive(st.none() | SCALARS,
                           lambda c: st.lists(c, max_size=4) | st.dictionaries(KEYS, c, max_size=3), max_leaves=6)


def paths_of(data, prefix: tuple = ()) -> list[tuple]:
    """Every key path of nested dicts (lists of dicts by index), the tables themselves included."""
    out = []
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for k, v in items:
        out.append((*prefix, k))
        out += paths_of(v, (*prefix, k))
    return out


@st.composite
def mutated(draw, base, values=TOML_VALUES):
    """``base`` (plain data) with one to three edits: a key's value replaced, a key removed, a key added."""
    data = json.loads(json.dumps(base))
    for _ in range(draw(st.integers(1, 3))):
        paths = paths_of(data)
        op = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
        if not paths or op == "add":
            parents = [p for p in [(), *paths] if isinstance(_get(data, p), dict)]
            parent = _get(data, draw(st.sampled_from(parents)))
            parent[draw(KEYS)] = draw(values)
            continue
        path = draw(st.sampled_from(paths))
        parent = _get(data, path[:-1])
        if op == "delete" and isinstance(parent, dict):
            del parent[path[-1]]
        else:
            parent[path[-1]] = draw(values)
    return data


def _get(data, path):
    for k in path:
        data = data[k]
    return data


@st.composite
def damaged(draw, text: bytes):
    """``text`` cut short, with bytes inserted, or with bytes flipped."""
    op = draw(st.sampled_from(["cut", "insert", "flip"]))
    at = draw(st.integers(0, len(text)))
    if op == "cut":
        return text[:at]
    if op == "insert":
        return text[:at] + draw(st.binary(min_size=1, max_size=8)) + text[at:]
    out = bytearray(text)
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(out) - 1))
        out[i] = draw(st.integers(0, 255))
    return bytes(out)


def snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
            for p in sorted(folder.rglob("*"))}


def holds(read: Callable[[Path], object], files: dict[str, bytes]) -> None:
    """Write ``files`` into a fresh folder, call ``read(folder)``: it returns, or raises ConfigError
    or UsageError in one line; every file is as it was."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for rel, data in files.items():
            (folder / rel).parent.mkdir(parents=True, exist_ok=True)
            (folder / rel).write_bytes(data)
        before = snapshot(folder)
        try:
            read(folder)
        except (ConfigError, UsageError) as e:
            assert str(e) and "\n" not in str(e), repr(str(e))
        assert snapshot(folder) == before, "the reader changed a file"


def toml_bytes(data: dict) -> bytes:
    return dump_toml(data).encode()


# -- robot TOML ----------------------------------------------------------------------------------------
SIM = tomllib.loads(SIM_TOML.read_text())
EMULATED = tomllib.loads(EMULATED_TOML.read_text())


def read_sim(folder: Path) -> None:
    from backends.sim.config import load_config

    load_config(folder / "robot.toml")


def read_emulated(folder: Path) -> None:
    from backends.emulated import load_config

    load_config(folder / "robot.toml")


@settings(max_examples=80, **SLOW)
@given(mutated(SIM))
def test_sim_robot_toml(data):
    holds(read_sim, {"robot.toml": toml_bytes(data)})


@settings(max_examples=60, **SLOW)
@given(mutated(EMULATED))
def test_emulated_robot_toml(data):
    holds(read_emulated, {"robot.toml": toml_bytes(data)})


@settings(max_examples=30, **SLOW)
@given(damaged(SIM_TOML.read_bytes()))
def test_robot_toml_bytes(text):
    holds(read_sim, {"robot.toml": text})


# -- learner profiles ----------------------------------------------------------------------------------
def _quick() -> dict:
    from devlearn.runs.profile import load_profile
    from robot_hal import configfile

    plain = configfile.to_plain(load_profile("quick"))
    plain.pop("profile", None)
    return plain


QUICK = _quick()


def read_profile(folder: Path) -> None:
    from devlearn.runs.profile import load_profile

    load_profile(str(folder / "p.toml"))


@settings(max_examples=80, **SLOW)
@given(mutated({"extends": "quick", **QUICK}))
def test_profile(data):
    holds(read_profile, {"p.toml": toml_bytes(data)})


@settings(max_examples=20, **SLOW)
@given(damaged(b'extends = "quick"\n[lcas]\npsi = 0.05\n[r1]\ncentres = 20\n'))
def test_profile_bytes(text):
    holds(read_profile, {"p.toml": text})


# -- experiment specs and folders ----------------------------------------------------------------------
SPEC = {"name": "x", "backend": "sim", "profile": "quick", "seeds": [0, 1], "curricula": ["developmental"],
        "record": False, "overrides": {"lcas.phi": [0.01, 0.02], "near_body.test_samples": 64}}


def read_spec(folder: Path) -> None:
    from devlearn.experiments.spec import load_spec

    load_spec(folder / "spec.toml")


@settings(max_examples=60, **SLOW)
@given(mutated(SPEC))
def test_experiment_spec(data):
    holds(read_spec, {"spec.toml": toml_bytes(data)})


def _experiment_files() -> dict[str, bytes]:
    import sys

    sys.path.insert(0, str(Path(__file__).parents[1] / "experiments"))
    from exp_helpers import fake_run

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        fake_run(root / "runs", "developmental-s0", "developmental", 0, 0.02, gap=0.001, tries=5)
        fake_run(root / "runs", "direct-s0", "direct", 0, 0.03, gap=0.0, tries=9)
        runs = [{"id": "developmental-s0", "overrides": {}}, {"id": "direct-s0", "overrides": {}}]
        (root / "experiment.json").write_text(json.dumps({"name": "e", "runs": runs, "swept": {}, "engine": None}))
        (root / "attempts.json").write_text(json.dumps({"direct-s0": {"result": "finished", "error": None}}))
        return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


EXPERIMENT = _experiment_files()
EXPERIMENT_JSON = sorted(EXPERIMENT)


def read_experiment(folder: Path) -> None:
    from devlearn.experiments.aggregate import claims, groups, load_runs

    runs, _, _ = load_runs(folder)
    claims(groups(runs))


@settings(max_examples=60, **SLOW)
@given(st.sampled_from(EXPERIMENT_JSON).flatmap(
    lambda rel: st.tuples(st.just(rel), mutated(json.loads(EXPERIMENT[rel]), JSON_VALUES))))
def test_experiment_folder(case):
    rel, data = case
    holds(read_experiment, {**EXPERIMENT, rel: json.dumps(data).encode()})


@settings(max_examples=20, **SLOW)
@given(st.sampled_from(EXPERIMENT_JSON).flatmap(lambda rel: st.tuples(st.just(rel), damaged(EXPERIMENT[rel]))))
def test_experiment_folder_bytes(case):
    rel, text = case
    holds(read_experiment, {**EXPERIMENT, rel: text})


# -- calibration: servo JSON, stereo camera_info YAML ----------------------------------------------------
def _servo_calibration() -> dict:
    from backends.emulated import load_config
    from backends.serial import save_calibration, servo_calibration

    loaded = load_config(EMULATED_TOML)
    description, serial = loaded.description, loaded.serial
    with tempfile.TemporaryDirectory() as tmp:
        save_calibration(Path(tmp) / "c.json", servo_calibration(description, serial))
        return json.loads((Path(tmp) / "c.json").read_text())


SERVOS = _servo_calibration()


def read_servos(folder: Path) -> None:
    import dataclasses

    from backends.emulated import load_config
    from backends.serial import servo_calibration

    loaded = load_config(EMULATED_TOML)
    description, serial = loaded.description, loaded.serial
    servo_calibration(description, dataclasses.replace(serial, calibration=folder / "c.json"))


@settings(max_examples=60, **SLOW)
@given(mutated(SERVOS, JSON_VALUES))
def test_servo_calibration_json(data):
    holds(read_servos, {"c.json": json.dumps(data).encode()})


def _camera_info() -> dict[str, str]:
    from backends.sim.config import load_config
    from robot_hal.camera_info import save_stereo_model

    with tempfile.TemporaryDirectory() as tmp:
        save_stereo_model(Path(tmp), load_config().description.camera.model())
        return {n: (Path(tmp) / n).read_text() for n in ("left.yaml", "right.yaml")}


CAMERA_INFO = _camera_info()


def read_stereo(folder: Path) -> None:
    from robot_hal.camera_info import load_stereo_model

    load_stereo_model(folder)


@settings(max_examples=60, **SLOW)
@given(st.sampled_from(sorted(CAMERA_INFO)).flatmap(
    lambda n: st.tuples(st.just(n), mutated(yaml.safe_load(CAMERA_INFO[n]), JSON_VALUES))))
def test_camera_info_yaml(case):
    name, data = case
    files = {n: t.encode() for n, t in CAMERA_INFO.items()}
    holds(read_stereo, {**files, name: yaml.safe_dump(data).encode()})


@settings(max_examples=20, **SLOW)
@given(damaged(CAMERA_INFO["left.yaml"].encode()))
def test_camera_info_bytes(text):
    holds(read_stereo, {"left.yaml": text, "right.yaml": CAMERA_INFO["right.yaml"].encode()})


# -- run folders ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def run_config(tmp_path_factory) -> dict:
    from .corpus import make_run_folder

    run = tmp_path_factory.mktemp("run") / "run"
    make_run_folder(run)
    yield json.loads((run / "config.json").read_text())
    shutil.rmtree(run, ignore_errors=True)


def read_run(folder: Path) -> None:
    from devlearn.runs.folder import read_run_config

    read_run_config(folder, "--resume")


def test_run_folder_config_json(run_config):
    @settings(max_examples=60, **SLOW)
    @given(mutated(run_config, JSON_VALUES))
    def check(data):
        holds(read_run, {"config.json": json.dumps(data).encode()})

    check()


# -- recordings -------------------------------------------------------------------------------------------
def read_recording(folder: Path) -> None:
    from devlearn.app.view import find_recording

    find_recording(folder / "run")


@settings(max_examples=40, **SLOW)
@given(st.one_of(st.binary(max_size=64), st.binary(max_size=32).map(lambda b: b"RRF2" + b),
                 damaged(b"RRF2\x00\x29\x00\x00\x01\x02\x00\x00")))
def test_recording(data):
    holds(read_recording, {"run/recording.rrd": data})
