"""One floating-point path on every x86-64 machine, so that a seed gives the same figures anywhere.

OpenBLAS picks its kernel for the CPU it finds, and NumPy picks its SIMD loops likewise. The kernels
round differently in the last bits, and the learner grows those bits into other decisions: on one
machine, the tiny curriculum's R1 test error was 0.0128 with OpenBLAS's Sandybridge kernel and
0.0291 with its Haswell kernel, the same seed. Both libraries read their choice from the environment
once, when they are loaded, so ``devlearn`` (whose package imports this first) sets it before NumPy
loads: OpenBLAS's Haswell kernel (AVX2 and FMA: Intel CPUs since 2013, AMD since 2015), and NumPy
without its AVX-512 loops. OpenCV is left alone: told to skip AVX-512 on a CPU without it, it prints
warnings at every start; whether its AVX-512 paths change a run's digits is not measured here.
Children (the Ray workers' runs) inherit the pin.

``DEVLEARN_NATIVE_NUMERICS=1`` keeps the libraries' own choice (faster on some CPUs, other last bits).
A CPU without AVX2 and FMA, or another architecture, keeps it too; :func:`state` says which held.
"""

from __future__ import annotations

import os
import platform
import sys

BLAS_CORE = "Haswell"
NUMPY_OFF = "X86_V4 AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL AVX512_SPR"
OPT_OUT = "DEVLEARN_NATIVE_NUMERICS"


def _cpu_has_avx2_fma() -> bool:
    try:
        with open("/proc/cpuinfo") as f:
            flags = next((line.split(":", 1)[1].split() for line in f if line.startswith("flags")), [])
    except OSError:
        return False
    return "avx2" in flags and "fma" in flags


def can_pin() -> bool:
    """Whether this machine can run the pinned path (an x86-64 Linux CPU with AVX2 and FMA)."""
    return platform.machine().lower() in ("x86_64", "amd64") and _cpu_has_avx2_fma()


def pin() -> None:
    """Set the pinned path for libraries loaded from now on, unless the user opted out. NumPy loaded
    already keeps its choice (:func:`state` reports it)."""
    if os.environ.get(OPT_OUT, "") not in ("", "0") or not can_pin():
        return
    os.environ["OPENBLAS_CORETYPE"] = BLAS_CORE
    os.environ["NPY_DISABLE_CPU_FEATURES"] = NUMPY_OFF


def _numpy_avx512() -> bool:
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:  # NumPy 1.x
        from numpy.core._multiarray_umath import __cpu_features__ as features
    off = set(NUMPY_OFF.split())
    return any(on for name, on in features.items() if name in off)


def state() -> dict:
    """``{"blas_core", "numpy_avx512", "pinned"}``: what this process computes with, and whether it is
    the pinned path (False: its figures may differ in the last bits from another machine's)."""
    import threadpoolctl  # loads nothing itself; reads the BLAS that NumPy loaded

    if "numpy" not in sys.modules:
        import numpy  # noqa: F401  (what a run would load)
    cores = [p.get("architecture") for p in threadpoolctl.threadpool_info() if p["user_api"] == "blas"]
    core = cores[0] if cores else None
    avx512 = _numpy_avx512()
    return {"blas_core": core, "numpy_avx512": avx512, "pinned": core == BLAS_CORE and not avx512}
