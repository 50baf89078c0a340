"""The driver's progress lines: done/total, failures, and an ETA that counts the runs going now."""

import io

from devlearn.experiments.status import ExperimentProgress


def test_progress_lines_count_runs_and_failures_and_estimate_what_is_left():
    out = io.StringIO()
    p = ExperimentProgress(total=5, done_before=1, slots=2, stream=out)
    for run in ("a", "b", "c"):
        p.started(run)
    p.result("a", {"kind": "failed", "error": "LearningError: boom", "wall_s": 3.0})
    p.result("b", {"kind": "finished", "error": None, "wall_s": 100.0})
    lines = out.getvalue().splitlines()
    assert lines[0] == "[1/5 done, 1 failed, ETA unknown] a FAILED: LearningError: boom"
    # 2 runs left (c, going, and one queued) of 100 s each, 2 at once: about 100 s.
    assert lines[1] == "[2/5 done, 1 failed, ETA 1m40s] b finished in 1m40s"
    p.checkpoint("c", 2)
    assert out.getvalue().splitlines()[-1] == "    c: stage 3 done, checkpoint saved"
