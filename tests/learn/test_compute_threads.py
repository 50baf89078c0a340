"""Every devlearn process does its linear algebra on one BLAS thread, whatever the environment asks:
a thread count changes the order of floating-point sums, so a run alone and the same run inside a
Ray worker (OMP_NUM_THREADS=1) would not give the same figures. Its image processing runs on one
OpenCV thread: the images are too small to be worth a second."""

import json
import os
import subprocess
import sys

import pytest

CODE = """
import json
{before}
import threadpoolctl
from devlearn.app.cli import main
try:
    main(["--help"])
except SystemExit:
    pass
{after}
blas = [p["num_threads"] for p in threadpoolctl.threadpool_info() if p["user_api"] == "blas"]
print("BLAS", json.dumps(blas))
print("OPENCV", cv2.getNumThreads())
"""


@pytest.mark.parametrize("opencv_loaded", ["before devlearn starts", "after"])
def test_a_devlearn_process_uses_one_blas_and_one_opencv_thread_even_when_the_environment_asks_for_more(
        opencv_loaded):
    env = {**os.environ, "OMP_NUM_THREADS": "2", "OPENBLAS_NUM_THREADS": "2", "MKL_NUM_THREADS": "2",
           "OPENCV_FOR_THREADS_NUM": "2"}
    early = opencv_loaded == "before devlearn starts"
    code = CODE.format(before="import cv2" if early else "", after="" if early else "import cv2")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("BLAS"))
    threads = json.loads(line.split(" ", 1)[1])
    assert threads and set(threads) == {1}, line
    assert "OPENCV 1" in out.stdout.splitlines(), out.stdout
