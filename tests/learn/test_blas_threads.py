"""Every devlearn process does its linear algebra on one BLAS thread, whatever the environment asks:
a thread count changes the order of floating-point sums, so a run alone and the same run inside a
Ray worker (OMP_NUM_THREADS=1) would not give the same figures."""

import json
import os
import subprocess
import sys

CODE = """
import json
import threadpoolctl
from devlearn.cli import main
try:
    main(["--help"])
except SystemExit:
    pass
blas = [p["num_threads"] for p in threadpoolctl.threadpool_info() if p["user_api"] == "blas"]
print("BLAS", json.dumps(blas))
"""


def test_a_devlearn_process_uses_one_blas_thread_even_when_the_environment_asks_for_more():
    env = {**os.environ, "OMP_NUM_THREADS": "2", "OPENBLAS_NUM_THREADS": "2", "MKL_NUM_THREADS": "2"}
    out = subprocess.run([sys.executable, "-c", CODE], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("BLAS"))
    threads = json.loads(line.split(" ", 1)[1])
    assert threads and set(threads) == {1}, line
