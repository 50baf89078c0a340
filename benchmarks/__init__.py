"""Benchmarks: each module writes its table under docs/results/ (``benchmarks.results``), stamped with
commit, machine and date. Run from the repository root with the project installed:
``python -m benchmarks.bench_rbf``. They import the project as installed, through public names."""

import devlearn  # noqa: E402, F401  (first: it pins the numerics before a benchmark imports NumPy)
