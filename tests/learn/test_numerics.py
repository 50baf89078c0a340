"""The same seed gives the same figures under any BLAS kernel: devlearn pins one before NumPy loads.

The probe is a conjugate-gradient fit on an ill-conditioned slab, which grows the last bits a kernel
rounds differently into visible digits (as the learner does into its decisions)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from devlearn import numerics

PROBE = """
import devlearn
import numpy as np
from devlearn.learning.rbf import RBFNetwork
rng = np.random.default_rng(0)
X = rng.uniform(-1, 1, (400, 4)) * [1, 0.1, 1, 0.1]
Y = np.sin(X @ rng.normal(size=(4, 3)))
net = RBFNetwork(40, 0.3, 0.1, seed=0, optimizer="cg").init(X, Y)
for _ in range(200):
    net.train_epoch(X, Y)
print(repr(float(net.weights.sum())), devlearn.numerics.state())
"""

pytestmark = pytest.mark.skipif(not numerics.can_pin(), reason="pinning needs an x86-64 CPU with AVX2 and FMA")


def probe(kernel: str, native: bool = False) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES")}
    env.update(OPENBLAS_CORETYPE=kernel, DEVLEARN_NATIVE_NUMERICS="1" if native else "0")
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, timeout=60,
                          check=True)
    return done.stdout.strip()


def test_two_forced_kernels_give_the_same_digits_and_would_not_without_the_pin():
    pinned = {kernel: probe(kernel) for kernel in ("Sandybridge", "Prescott")}
    assert pinned["Sandybridge"] == pinned["Prescott"]
    assert "'blas_core': 'Haswell'" in pinned["Sandybridge"] and "'pinned': True" in pinned["Sandybridge"]
    native = probe("Sandybridge", native=True)
    # The probe can see a kernel: left to the user's choice, the digits (and the state) differ.
    assert native.split()[0] != pinned["Sandybridge"].split()[0]
    assert "'blas_core': 'Sandybridge'" in native and "'pinned': False" in native


def test_the_test_process_computes_on_the_pinned_path_as_a_run_does():
    # tests/conftest.py imports devlearn before anything loads NumPy, so in-process runs compare
    # with the subprocess ones digit for digit.
    assert numerics.state() == {"blas_core": numerics.BLAS_CORE, "numpy_avx512": False, "pinned": True}
