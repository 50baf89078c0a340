"""A run folder read back: its ``config.json`` checked against the shape devlearn writes and its
fingerprint, and the robot TOML it was started with checked against what the run used. What
``--resume``, ``evaluate --run`` and the benchmarks that reopen a run share."""

from __future__ import annotations

from pathlib import Path

from devlearn.errors import UsageError
from devlearn.learning.curriculum import RunSpec
from devlearn.learning.stages import CURRICULA
from devlearn.runs.checkpoint import config_fingerprint
from devlearn.runs.profile import LearnerConfig
from robot_hal import ConfigError, configfile

CONFIG_FILE = "config.json"
# What config.json holds, and the type of each entry (the reader checks the shape of what it reads).
CONFIG_SHAPE = {"backend": str, "seed": int, "learner": dict, "robot": dict, "fingerprint": str}
KIND_NAMES = {str: "a string", int: "an integer", dict: "an object", list: "a list"}
REPORT_FILE = "report.json"


def require_new_folder(out: Path, option: str) -> None:
    """A command writes only into a folder that does not exist yet or is empty (UsageError)."""
    if out.exists() and not (out.is_dir() and not any(out.iterdir())):
        raise UsageError(f"{option} {out}: exists and is not an empty folder (nothing was written)")


def read_run_config(run_dir: Path, option: str) -> tuple[dict, LearnerConfig]:
    """The ``config.json`` a run wrote and its learner profile; a UsageError naming ``option`` when
    it is not there or not of the shape devlearn writes."""
    path = run_dir / CONFIG_FILE
    if not run_dir.is_dir():
        raise UsageError(f"{option} {run_dir}: no such run folder (not a devlearn run folder)")
    if not path.is_file():
        raise UsageError(f"{option} {run_dir}: not a devlearn run folder (no {CONFIG_FILE})")
    saved = configfile.read_json(path)
    if not isinstance(saved, dict):
        raise UsageError(f"{option} {run_dir}: {CONFIG_FILE} is not a devlearn run config (not an object)")
    for key, kind in CONFIG_SHAPE.items():
        if not isinstance(saved.get(key), kind) or isinstance(saved.get(key), bool):
            raise UsageError(f"{option} {run_dir}: {CONFIG_FILE}: {key}: expected {KIND_NAMES[kind]}")
    if not isinstance(saved.get("robot_config"), str | None):
        raise UsageError(f"{option} {run_dir}: {CONFIG_FILE}: robot_config: expected a path or null")
    if saved.get("curriculum", "developmental") not in CURRICULA:
        raise UsageError(f"{option} {run_dir}: {CONFIG_FILE}: curriculum: expected one of {', '.join(CURRICULA)}")
    check_seed(saved["seed"], f"{path}: seed")
    if config_fingerprint(RunSpec.from_saved(saved).as_dict()) != saved["fingerprint"]:
        raise UsageError(f"{option} {run_dir}: {CONFIG_FILE} does not match its fingerprint (edited by hand?)")
    # Runs made while the closed loop's settings were a profile table saved one; they are evaluate's now.
    learner = {k: v for k, v in saved["learner"].items() if k != "closed_loop"}
    return saved, configfile.build(LearnerConfig, learner, source=str(path), key="learner")


def check_seed(seed: int, what: str = "--seed") -> None:
    if not 0 <= seed < 2 ** 32:
        raise UsageError(f"{what} {seed}: expected an integer in 0..{2 ** 32 - 1}")


def robot_file_data(robot_path: Path | None) -> dict:
    return configfile.read_robot_toml(robot_path) if robot_path else {}


def saved_robot_path(saved: dict, run_dir: Path, option: str) -> Path | None:
    """The robot TOML a run was started with, provided it still holds what the run used (the
    fingerprint covers the file's content, not its path)."""
    robot_path = Path(saved["robot_config"]) if saved.get("robot_config") else None
    try:
        data = robot_file_data(robot_path)
    except ConfigError as e:
        raise UsageError(f"{option} {run_dir}: the run's robot config: {e}") from None
    if data != saved["robot"]:
        raise UsageError(f"{option} {run_dir}: the robot config {robot_path} changed since the run started "
                         "(restore it, or start a new run)")
    return robot_path
