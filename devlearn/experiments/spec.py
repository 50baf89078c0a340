"""An experiment spec (TOML) and the grid of runs it names.

    backend = "sim"
    profile = "quick"                 # a shipped profile name, or a TOML path relative to the spec
    seeds = [0, 1]                    # or {start = 0, count = 50}
    curricula = ["developmental", "direct"]
    record = false                    # bring each run's .rrd recording back too
    robots = 1                        # bodies per run (devlearn --robots N): N CPUs per run
    [overrides]                       # any profile key by its dotted name
    "lcas.phi" = [0.01, 0.02]         # a list sweeps; a list of lists sweeps a key whose value is a list
    "near_body.test_samples" = 512    # one value applies to every run

The runs are the product seeds x curricula x every swept value. Every run's profile is resolved here,
on the driver, into plain data, so the nodes need no file of the spec's.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_origin

from devlearn_experiments import shipped

from devlearn.learning.stages import CURRICULA
from devlearn.runs.checkpoint import config_fingerprint
from devlearn.runs.profile import load_profile, nest, profile_key_type
from robot_hal import ConfigError, backend_names, configfile

SPEC_KEYS = ("name", "backend", "profile", "seeds", "curricula", "record", "robots", "overrides")
# More runs than this is a typo, not an experiment (the paper's grid is 100): refused before the
# grid is built, which would take minutes and gigabytes.
MAX_RUNS = 10_000
SEED_LIMIT = 2 ** 32  # numpy's seeds
NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]{0,99}")  # the default folder's name: never a path
SHIPPED_SPECS = shipped()


@dataclass(frozen=True)
class RunJob:
    """One cell of the grid: everything a node needs to make the run folder."""

    id: str
    backend: str
    seed: int
    curriculum: str
    overrides: dict  # dotted key -> value, only the swept and fixed overrides of the spec
    learner: dict  # the whole resolved profile as plain data
    record: bool
    robots: int = 1  # bodies playing the run's tries (devlearn --robots N)

    def as_dict(self) -> dict:
        # One robot is not written, so an experiment of one-robot runs keeps the fingerprint it had.
        out = dataclasses.asdict(self)
        if self.robots == 1:
            del out["robots"]
        return out


@dataclass(frozen=True)
class Spec:
    path: Path
    name: str
    backend: str
    profile: str  # the profile's own name (quick, default, paper, or the TOML file's stem)
    seeds: tuple[int, ...]
    curricula: tuple[str, ...]
    record: bool
    fixed: dict  # dotted key -> one value
    swept: dict  # dotted key -> list of values
    runs: tuple[RunJob, ...]

    @property
    def fingerprint(self) -> str:
        """What makes two invocations the same experiment: the runs and what each one runs."""
        return config_fingerprint([r.as_dict() for r in self.runs])


def spec_path(given: str) -> Path:
    """A spec file path, or the name of a shipped spec (``quick-smoke`` -> its shipped copy)."""
    path = Path(given)
    if path.exists() or given.endswith(".toml") or "/" in given:
        return path
    shipped = SHIPPED_SPECS / f"{given}.toml"
    if shipped.exists():
        return shipped
    names = ", ".join(sorted(p.stem for p in SHIPPED_SPECS.glob("*.toml")))
    raise ConfigError(f"{given}: no such spec file or shipped spec (shipped: {names})")


def _fail(path: Path, key: str, msg: str) -> ConfigError:
    return ConfigError(f"{path}: {key}: {msg}")


def _field_type(path: Path, dotted: str) -> Any:
    """The declared type of a profile key (``lcas.phi`` -> float); an unknown key fails here."""
    try:
        return profile_key_type(dotted)
    except ValueError as e:
        raise _fail(path, f"overrides.{dotted}", str(e)) from None


def _value_text(v: Any) -> str:
    return re.sub(r"[^A-Za-z0-9._+-]", "_", json.dumps(v, separators=(",", ":")).strip('"'))


def run_id(curriculum: str, seed: int, swept: dict) -> str:
    return "-".join([curriculum, f"s{seed}", *(f"{k}={_value_text(v)}" for k, v in swept.items())])


def _seeds(path: Path, value: Any) -> tuple[int, ...]:
    if isinstance(value, Mapping):
        extra = sorted(set(value) - {"start", "count"})
        if extra or "count" not in value:
            raise _fail(path, "seeds", "expected a list of integers or a table {start = S, count = N}")
        start, count = value.get("start", 0), value["count"]
        if not all(isinstance(x, int) and not isinstance(x, bool) for x in (start, count)) or count < 1 or start < 0:
            raise _fail(path, "seeds", f"start must be an integer >= 0 and count >= 1, got {dict(value)}")
        if count > MAX_RUNS:
            raise _fail(path, "seeds", f"count = {count}: more than {MAX_RUNS} runs")
        if start + count > SEED_LIMIT:
            raise _fail(path, "seeds", f"seeds must be below {SEED_LIMIT}, got up to {start + count - 1}")
        return tuple(range(start, start + count))
    if not isinstance(value, list) or not value:
        raise _fail(path, "seeds", f"expected a non-empty list of integers or {{start, count}}, got {value!r}")
    for s in value:
        if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < SEED_LIMIT:
            raise _fail(path, "seeds", f"expected integers >= 0 and < {SEED_LIMIT}, got {configfile.describe(s)}")
    if len(set(value)) != len(value):
        raise _fail(path, "seeds", "a seed is listed twice")
    return tuple(value)


def _curricula(path: Path, value: Any) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value:
        raise _fail(path, "curricula", f"expected a non-empty list of {', '.join(CURRICULA)}, got {value!r}")
    for c in value:
        if c not in CURRICULA:
            raise _fail(path, "curricula", f"expected {' or '.join(CURRICULA)}, got {c!r}")
    if len(set(value)) != len(value):
        raise _fail(path, "curricula", "a curriculum is listed twice")
    return tuple(value)


def _overrides(path: Path, value: Any) -> tuple[dict, dict]:
    if not isinstance(value, Mapping):
        raise _fail(path, "overrides", f"expected a table of dotted profile keys, got {value!r}")
    fixed, swept = {}, {}
    for key, v in value.items():
        if isinstance(v, Mapping):
            raise _fail(path, f"overrides.{key}", "expected a value or a list of values, not a table "
                                                  "(quote dotted keys: \"lcas.phi\" = ...)")
        tp = _field_type(path, key)
        takes_list = get_origin(tp) is tuple
        sweep = isinstance(v, list) and (not takes_list or (bool(v) and all(isinstance(x, list) for x in v)))
        if sweep:
            if not v:
                raise _fail(path, f"overrides.{key}", "an empty list sweeps nothing")
            if len({json.dumps(x) for x in v}) != len(v):
                raise _fail(path, f"overrides.{key}", "a value is listed twice")
            swept[key] = list(v)
        else:
            fixed[key] = v
    return fixed, swept


def load_spec(given: str | Path) -> Spec:
    """Read and check a spec; every error is a ConfigError naming the file and the key."""
    path = spec_path(str(given))
    data = configfile.read_toml(path)
    unknown = sorted(set(data) - set(SPEC_KEYS))
    if unknown:
        raise _fail(path, unknown[0], f"unknown key (expected one of: {', '.join(SPEC_KEYS)})")
    for key in ("profile", "seeds", "curricula"):
        if key not in data:
            replay = set(data) <= set(REPLAY_KEYS)  # a replay spec names no runs of its own
            raise _fail(path, key, "missing required key" + (
                " (a spec of name and [overrides] alone is a replay spec: devlearn experiment replay SOURCE "
                "SPEC)" if replay else ""))
    backend = data.get("backend", "sim")
    if backend not in backend_names():
        raise _fail(path, "backend", f"expected one of {', '.join(backend_names())}, got {backend!r}")
    name = data.get("name", path.stem)
    if "name" in data and (not isinstance(name, str) or not NAME.fullmatch(name)):
        raise _fail(path, "name", f"expected a name of letters, digits, '.', '_' and '-' (it names the folder "
                                  f"runs/experiment-<name>), got {configfile.describe(name)}")
    record = data.get("record", False)
    if not isinstance(record, bool):
        raise _fail(path, "record", f"expected true or false, got {record!r}")
    robots = data.get("robots", 1)
    if isinstance(robots, bool) or not isinstance(robots, int) or not 1 <= robots <= 64:
        raise _fail(path, "robots", f"expected a whole number of robots per run, 1..64, "
                                    f"got {configfile.describe(robots)}")
    if robots > 1 and backend == "serial":
        raise _fail(path, "robots", "a physical fleet is out of scope (each real body needs its own learned maps)")
    profile = data["profile"]
    if not isinstance(profile, str) or not profile:
        raise _fail(path, "profile", f"expected a profile name or a .toml path, got {profile!r}")
    if profile.endswith(".toml") or "/" in profile:
        profile = str((path.parent / profile).resolve())
    seeds = _seeds(path, data["seeds"])
    curricula = _curricula(path, data["curricula"])
    fixed, swept = _overrides(path, data.get("overrides", {}))
    size = len(seeds) * len(curricula) * math.prod(len(v) for v in swept.values())
    if size > MAX_RUNS:
        raise _fail(path, "overrides" if swept else "seeds",
                    f"the grid has {size} runs ({len(seeds)} seeds x {len(curricula)} curricula"
                    f"{''.join(f' x {len(v)} {k}' for k, v in swept.items())}); at most {MAX_RUNS}")

    runs, profile_name = [], None
    for values in itertools.product(*swept.values()):
        point = dict(zip(swept, values, strict=True))
        overrides = {**fixed, **point}
        try:
            cfg = load_profile(profile, nest(overrides))
        except ConfigError as e:
            where = f" (with {', '.join(f'{k} = {v!r}' for k, v in point.items())})" if point else ""
            raise ConfigError(f"{path}: profile {data['profile']!r}{where}: {e}") from None
        profile_name = cfg.profile
        learner = configfile.to_plain(cfg)
        for curriculum in curricula:
            for seed in seeds:
                runs.append(RunJob(run_id(curriculum, seed, point), backend, seed, curriculum, overrides, learner,
                                   record, robots))
    if len({r.id for r in runs}) != len(runs):
        raise _fail(path, "overrides", "two swept values give the same run folder name")
    return Spec(path, name, backend, profile_name, seeds, curricula, record, fixed, swept, tuple(runs))


REPLAY_KEYS = ("name", "curricula", "overrides")


def load_replay_spec(given: str | Path, sources: list) -> tuple[Spec, dict[str, Path]]:
    """A replay spec (``name``, optionally ``curricula``, and an ``[overrides]`` grid of learner keys,
    as an experiment spec's) applied to every run of ``sources`` (aggregate.Run: the finished runs of
    a folder) of those curricula: one job per run and grid point, and each job's run folder. Every
    error is one line naming the file and the key."""
    from devlearn.learning.replay import check_settings
    from devlearn.runs.profile import LearnerConfig, with_settings

    path = spec_path(str(given))
    data = configfile.read_toml(path)
    unknown = sorted(set(data) - set(REPLAY_KEYS))
    if unknown:
        raise _fail(path, unknown[0], f"unknown key of a replay spec (expected one of: {', '.join(REPLAY_KEYS)}; "
                                      "what the runs collected comes from the source folder)")
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not NAME.fullmatch(name):
        raise _fail(path, "name", f"expected a name of letters, digits, '.', '_' and '-', got "
                                  f"{configfile.describe(name)}")
    fixed, swept = _overrides(path, data.get("overrides", {}))
    if "curricula" in data:
        wanted = _curricula(path, data["curricula"])
        sources = [src for src in sources if src.curriculum in wanted]
        if not sources:
            raise _fail(path, "curricula", f"the source folder has no finished {' or '.join(wanted)} run")
    size = len(sources) * math.prod(len(v) for v in swept.values())
    if size > MAX_RUNS:
        raise _fail(path, "overrides", f"the grid has {size} replays ({len(sources)} runs"
                                       f"{''.join(f' x {len(v)} {k}' for k, v in swept.items())}); at most {MAX_RUNS}")
    saved = {src.id: configfile.build(LearnerConfig, src.config["learner"], source=str(src.folder), key="learner")
             for src in sources}
    runs, folders = [], {}
    for values in itertools.product(*swept.values()):
        point = dict(zip(swept, values, strict=True))
        overrides = {**fixed, **point}
        for src in sources:
            check_settings(overrides, saved[src.id], where=f"{path}: overrides.")
            learner = configfile.to_plain(with_settings(saved[src.id], overrides, f"{path}: overrides"))
            runs.append(RunJob("-".join([src.id, *(f"{k}={_value_text(v)}" for k, v in point.items())]),
                               src.config["backend"], src.config["seed"], src.curriculum, overrides, learner, False))
            folders[runs[-1].id] = src.folder
    if len({r.id for r in runs}) != len(runs):
        raise _fail(path, "overrides", "two replays get the same folder name (two source runs of one name?)")
    profiles = sorted({str(r.learner.get("profile")) for r in runs})
    spec = Spec(path, name, "+".join(sorted({r.backend for r in runs})), "+".join(profiles),
                tuple(sorted({r.seed for r in runs})), tuple(sorted({r.curriculum for r in runs})), False, fixed,
                swept, tuple(runs))
    return spec, folders
