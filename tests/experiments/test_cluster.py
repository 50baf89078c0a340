"""A 2-node Ray cluster on this machine (``ray.cluster_utils.Cluster``, loopback only): the driver
joins it by ``--address``, each node runs a run in a scratch folder of its own, and every run folder
arrives complete in the experiment folder on the driver's side.

The grid is 1 seed x 2 curricula of the micro profile; ``DEVLEARN_CLUSTER_SPEC=quick-smoke`` runs
the shipped quick-smoke spec instead (4 quick runs: minutes)."""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from exp_helpers import check_run_folder, cli, write_spec  # noqa: E402

# A guard against a hang, not a timing target: the micro grid takes about a minute on a busy 2-core machine.
HANG_S = 600 if not os.environ.get("DEVLEARN_CLUSTER_SPEC") else 3600
SPEC = 'name = "cluster"\nprofile = "micro.toml"\nseeds = [0]\ncurricula = ["developmental", "direct"]\n'


def ray_listeners() -> list[str]:
    """Local addresses of the TCP listeners of Ray's processes (by their command lines), from ``ss -ltnp``."""
    out = subprocess.run(["ss", "-ltnp"], capture_output=True, text=True).stdout.splitlines()
    found = []
    for line in out[1:]:
        for pid in re.findall(r"pid=(\d+)", line):
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if "ray" in cmd.split("/")[-1] or "/ray/" in cmd or "gcs_server" in cmd or "raylet" in cmd:
                found.append(line.split()[3])
                break
    return found


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"  # every listener on 127.0.0.1
    from ray.cluster_utils import Cluster

    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    try:
        c.add_node(num_cpus=1)
        c.wait_for_nodes()
        listeners = ray_listeners() if shutil.which("ss") else None
        root = tmp_path_factory.mktemp("cluster")
        given = os.environ.get("DEVLEARN_CLUSTER_SPEC")
        spec = given or str(write_spec(root / "spec", SPEC))
        out = root / "out"
        try:
            proc = subprocess.run(cli("experiment", "run", spec, "--out", str(out), "--address", c.address),
                                  capture_output=True, text=True, timeout=HANG_S)
        except subprocess.TimeoutExpired as e:  # fail with what it printed, not hang the suite
            err = e.stderr.decode(errors="replace") if isinstance(e.stderr, bytes) else e.stderr or ""
            proc = subprocess.CompletedProcess(e.cmd, None, "", f"no exit after {HANG_S} s; stderr:\n{err}")
        yield {"proc": proc, "out": out, "listeners": listeners, "address": c.address}
    finally:
        c.shutdown()


def test_the_cluster_listens_on_loopback_only(cluster):
    assert cluster["address"].startswith("127.0.0.1:")
    if cluster["listeners"] is None:
        pytest.skip("no ss on this machine")
    assert cluster["listeners"], "ss shows no listener of Ray's processes"
    assert all(a.startswith(("127.0.0.1:", "[::1]:", "[::ffff:127.0.0.1]:")) for a in cluster["listeners"]), \
        cluster["listeners"]


def test_every_run_folder_arrives_complete_on_the_driver_side(cluster):
    proc, out = cluster["proc"], cluster["out"]
    assert proc.returncode == 0, proc.stderr
    assert f"joined the Ray cluster at {cluster['address']} (--address" in proc.stderr, proc.stderr
    meta = json.loads((out / "experiment.json").read_text())
    assert meta["engine"]["nodes"] == 2 and meta["engine"]["cpus"] == 2
    for job in meta["runs"]:
        check_run_folder(out / "runs" / job["id"], job["curriculum"])
        assert not list((out / "runs" / job["id"]).rglob("*.rrd")), "the recording comes back only when asked"
    attempts = json.loads((out / "attempts.json").read_text())
    assert {a["result"] for a in attempts.values()} == {"finished"} and len(attempts) == len(meta["runs"])
    # Each node has one CPU, so the two runs went to the two nodes at once.
    assert len({a["node"] for a in attempts.values()}) == 2, attempts
