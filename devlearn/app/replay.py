"""``devlearn replay RUN [--set KEY=VALUE ...] [--out DIR]``: a finished run's learning again, from
its saved sample pools, with its own profile or other learner keys (devlearn/learning/replay.py).
Writes config.json, report.json, the figures (unless ``--no-figures``) and a copy of the pools into
a new folder; the run is only read."""

from __future__ import annotations

import argparse
import re
import shutil
from pathlib import Path

from devlearn.errors import UsageError
from devlearn.learning.curriculum import RunSpec
from devlearn.runs.checkpoint import config_fingerprint, write_json_atomic
from devlearn.runs.folder import CONFIG_FILE, REPORT_FILE, read_run_config, require_new_folder
from devlearn.runs.profile import apply_settings
from devlearn.runs.provenance import provenance
from robot_hal import ConfigError, configfile


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run", type=Path, metavar="RUN", help="a finished run folder")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a learner key to change (r1.*, r2.*, lcas.*, fewer training samples); repeatable")
    parser.add_argument("--out", type=Path, default=None,
                        help="the folder to write (new, or empty; default RUN/replays/<the settings>)")
    parser.add_argument("--no-figures", dest="figures", action="store_false",
                        help="write no figures (an experiment's replays: its report draws its own)")
    parser.set_defaults(func=run)


def default_out(run_dir: Path, dotted: dict) -> Path:
    name = "_".join(f"{k}={v}" for k, v in dotted.items()) or "own-profile"
    return run_dir / "replays" / re.sub(r"[^A-Za-z0-9_.=+-]", "-", name)


def read_pools(run_dir: Path) -> dict:
    from devlearn.learning.learner import SamplePool

    pools = {}
    for path in sorted((run_dir / "pools").glob("*.npz")):
        try:
            pools[path.stem] = SamplePool.load(path)
        except (OSError, ValueError, KeyError) as e:
            raise UsageError(f"replay {path}: not a sample pool devlearn wrote ({str(e)[:80]})") from None
    return pools


def run(args: argparse.Namespace) -> int:
    run_dir = args.run
    saved, cfg = read_run_config(run_dir, "replay")
    report_path = run_dir / REPORT_FILE
    if not report_path.is_file():
        raise UsageError(f"replay {run_dir}: the run has not finished (no {REPORT_FILE}); finish it with --resume")
    original = configfile.read_json(report_path)
    if not isinstance(original, dict) or not isinstance(original.get("stages"), list) or len(original["stages"]) != 5:
        raise UsageError(f"replay {report_path}: not a report devlearn wrote (no five stages)")
    # Imported only now: the learner is what this command alone needs.
    from devlearn.learning.replay import check_settings, replay

    try:
        new_cfg, dotted = apply_settings(cfg, args.set)
    except ConfigError as e:
        raise UsageError(str(e)) from None
    check_settings(dotted, cfg)
    out = args.out or default_out(run_dir, dotted)
    require_new_folder(out, "replay --out")
    report = replay(new_cfg, saved["seed"], saved.get("curriculum", "developmental"), read_pools(run_dir), original)
    report["replay"] = {"run": str(run_dir), "set": dotted}
    # The replay's own config.json: the run's, with the profile it learned under.
    config = {**saved, "learner": configfile.to_plain(new_cfg), "set": {**saved.get("set", {}), **dotted},
              "replay": report["replay"], "devlearn": provenance()}
    config["fingerprint"] = config_fingerprint(RunSpec.from_saved(config).as_dict())
    try:
        out.mkdir(parents=True, exist_ok=True)
        if args.figures:
            from devlearn.recording.figures import write_figures  # matplotlib: only when drawing

            write_figures(report, out / "figures")
        for pool in sorted((run_dir / "pools").glob("*.npz")):  # what it learned from, beside it
            (out / "pools").mkdir(exist_ok=True)
            shutil.copyfile(pool, out / "pools" / pool.name)
        write_json_atomic(out / CONFIG_FILE, config)
        write_json_atomic(out / REPORT_FILE, report)
    except OSError as e:
        raise UsageError(f"replay --out {out}: cannot write there ({e.strerror or e})") from None
    for name, net in report["networks"].items():
        print(f"{name}: test error {net['test_error']:.4f} (the run: {original['networks'][name]['test_error']:.4f})")
    print(f"replay folder: {out}")
    return 0
