"""Ray starts its workers at nice 15: beside ordinary work at nice 0 (a build, another run, a busy
loop) an experiment's runs then get a few per cent of a core, and a grid of two micro runs took
over 10 minutes. The tests run the workers at the driver's priority, so the suite holds on a busy
machine; ``devlearn experiment run`` itself keeps Ray's default (docs/experiments.md)."""

import os

os.environ.setdefault("RAY_worker_niceness", "0")
