"""Ray starts its workers at nice 15: beside ordinary work at nice 0 (a build, another run, a busy
loop) an experiment's runs then get a few per cent of a core, and a grid of two micro runs took
over 10 minutes. ``devlearn experiment run`` starts its local Ray at the driver's priority itself
(``--nice 0``); the clusters the tests make with ``ray.cluster_utils`` and ``ray start`` read it
from the environment, so the suite holds on a busy machine (docs/experiments.md)."""

import os

os.environ.setdefault("RAY_worker_niceness", "0")
