"""`devlearn experiment` on bad input: one line, exit 2, nothing written or overwritten."""

import json
import socket
import subprocess
import sys
from pathlib import Path

from devlearn.app.cli import main
from devlearn.experiments.folder import ExperimentFolder
from devlearn.experiments.spec import load_spec
from devlearn.runs.provenance import provenance

HERE = Path(__file__).parent
SPEC = 'profile = "micro.toml"\nseeds = [0]\ncurricula = ["developmental"]\n'


def spec_file(tmp_path: Path, text: str = SPEC) -> Path:
    (tmp_path / "micro.toml").write_text((HERE / "micro.toml").read_text())
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return path


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_unknown_override_key_exit_2_and_no_folder(tmp_path, capsys):
    spec = spec_file(tmp_path, SPEC + '[overrides]\n"lcas.phy" = 0.03\n')
    assert main(["experiment", "run", str(spec), "--out", str(tmp_path / "out")]) == 2
    assert "overrides.lcas.phy: unknown profile key 'lcas.phy'" in one_line_error(capsys)
    assert not (tmp_path / "out").exists()


def test_unreachable_address_exit_2_before_anything_runs(tmp_path, capsys):
    with socket.socket() as s:  # a loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "out"
    argv = ["experiment", "run", str(spec_file(tmp_path)), "--out", str(out), "--address", f"127.0.0.1:{port}"]
    assert main(argv) == 2
    assert f"--address 127.0.0.1:{port}: no Ray cluster answers there" in one_line_error(capsys)
    assert not out.exists()


def test_a_folder_of_another_experiment_is_not_touched(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "experiment.json").write_text(json.dumps({"name": "other", "spec": "x.toml", "fingerprint": "abc"}))
    before = (out / "experiment.json").read_bytes()
    assert main(["experiment", "run", str(spec_file(tmp_path)), "--out", str(out)]) == 2
    assert "holds another experiment ('other'" in one_line_error(capsys)
    assert (out / "experiment.json").read_bytes() == before and sorted(p.name for p in out.iterdir()) == [
        "experiment.json"]


def test_a_folder_holding_something_else_is_not_touched(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["experiment", "run", str(spec_file(tmp_path)), "--out", str(out)]) == 2
    assert "not empty and not an experiment folder" in one_line_error(capsys)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_bad_workers_and_missing_report_folder(tmp_path, capsys):
    assert main(["experiment", "run", str(spec_file(tmp_path)), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert "--workers 0: need at least 1" in one_line_error(capsys)
    assert main(["experiment", "report", str(tmp_path / "nothing")]) == 2
    assert "no such experiment folder" in one_line_error(capsys)
    (tmp_path / "empty").mkdir()
    assert main(["experiment", "report", str(tmp_path / "empty")]) == 2
    assert "no finished run folder" in one_line_error(capsys)


def test_without_ray_one_line_says_how_to_install_it(tmp_path):
    code = ("import sys; sys.modules['ray'] = None\n"  # makes `import ray` fail as if it were not installed
            "from devlearn.app.cli import main\n"
            f"sys.exit(main(['experiment', 'run', {str(spec_file(tmp_path))!r}, '--out', {str(tmp_path / 'o')!r}]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'devlearn[experiments]'" in lines[0], lines


def test_a_folder_of_other_code_is_not_resumed(tmp_path, capsys):
    spec = spec_file(tmp_path)
    out = tmp_path / "out"
    ExperimentFolder(out).claim(load_spec(spec))
    meta = json.loads((out / "experiment.json").read_text())
    assert meta["code"] == provenance()
    meta["code"] = {"version": "0.0.1", "commit": "0123456789ab"}
    (out / "experiment.json").write_text(json.dumps(meta))
    before = (out / "experiment.json").read_bytes()
    assert main(["experiment", "run", str(spec), "--out", str(out)]) == 2
    assert "runs are of devlearn 0.0.1 at commit 0123456789ab" in one_line_error(capsys)
    assert (out / "experiment.json").read_bytes() == before


def test_a_replay_spec_given_to_experiment_run_says_which_command_takes_it(capsys):
    assert main(["experiment", "run", "replay-lcas", "--out", "/nonexistent/never"]) == 2
    err = one_line_error(capsys)
    assert "profile: missing required key" in err and "devlearn experiment replay SOURCE SPEC" in err
