"""A fleet's bodies wherever Ray puts them: a run of two robots on a 2-node Ray cluster on this
machine (``ray.cluster_utils.Cluster``, loopback only; the driver joins by ``--address``) and the
same run as an experiment's (``robots = 2`` in the spec, its own local Ray) learn the same, digit for
digit: the samples are merged in robot order, wherever each body ran."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.e2e.test_run_sim import learning_figures

MICRO = Path(__file__).parents[1] / "recording" / "micro.toml"
HANG_S = 900  # a guard against a hang: each run takes about a minute on a busy 2-core machine


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "devlearn", *args]


@pytest.fixture(scope="module")
def two_ways(tmp_path_factory):
    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"  # every listener on 127.0.0.1
    from ray.cluster_utils import Cluster

    root = tmp_path_factory.mktemp("fleet-cluster")
    (root / "spec").mkdir()
    (root / "spec" / "micro.toml").write_text(MICRO.read_text())
    spec = root / "spec" / "fleet.toml"
    spec.write_text('name = "fleet"\nprofile = "micro.toml"\nseeds = [3]\ncurricula = ["developmental"]\nrobots = 2\n')
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        on_cluster = subprocess.Popen(cli("--backend", "sim", "--profile", str(MICRO), "--robots", "2", "--seed", "3",
                                          "--rerun", "off", "--address", cluster.address, "--out", str(root / "run")),
                                      stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        experiment = subprocess.run(cli("experiment", "run", str(spec), "--out", str(root / "exp")),
                                    capture_output=True, text=True, timeout=HANG_S)
        _, err = on_cluster.communicate(timeout=HANG_S)
        yield {"root": root, "cluster_rc": on_cluster.returncode, "cluster_err": err, "address": cluster.address,
               "experiment": experiment}
    finally:
        cluster.shutdown()


def test_a_fleet_on_a_cluster_learns_what_the_same_fleet_learns_in_an_experiment(two_ways):
    assert two_ways["cluster_rc"] == 0, two_ways["cluster_err"][-2000:]
    assert f"on the Ray cluster at {two_ways['address']}" in two_ways["cluster_err"]
    assert two_ways["experiment"].returncode == 0, two_ways["experiment"].stderr[-2000:]
    on_cluster = json.loads((two_ways["root"] / "run" / "report.json").read_text())
    in_experiment = json.loads((two_ways["root"] / "exp" / "runs" / "developmental-s3" / "report.json").read_text())
    assert on_cluster["fleet"] == in_experiment["fleet"] == {"robots": 2}
    assert learning_figures(on_cluster) == learning_figures(in_experiment)


def test_an_address_without_a_fleet_or_without_a_cluster_is_one_line(tmp_path):
    for argv, says in ((["--address", "127.0.0.1:1"], "only with --robots N > 1"),
                       (["--robots", "2", "--address", "127.0.0.1:1"], "no Ray cluster answers there")):
        done = subprocess.run(cli("--backend", "sim", "--profile", str(MICRO), *argv, "--out", str(tmp_path / "r")),
                              capture_output=True, text=True, timeout=120)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2 and says in lines[-1], done.stderr
        assert sum("Traceback" in ln for ln in lines) == 0, done.stderr
