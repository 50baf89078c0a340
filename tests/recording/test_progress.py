"""The terminal view of a run: phases with their real totals, G against phi, nothing but lines when piped."""

import io

from rich.console import Console

from devlearn.recording.progress import ProgressSink
from devlearn.runs.profile import load_profile


def feed(sink: ProgressSink) -> None:
    sink.log_event("constraint shoulder_elbow lifted: learning hand_eye (up to 400 epochs)")
    for n in range(1, 101):
        sink.log_scalar("samples/hand_eye", n)
    sink.log_event("hand_eye: 100 samples from 103 tries; misses: 2 could not fixate, 1 dropped the toy")
    for g in (0.3, 0.1, 0.019):
        sink.log_scalar("lcas/shoulder_elbow/G", g)
    sink.log_event("stage shoulder_elbow saturated at epoch 3, G=0.019")
    for k in range(1, 6):
        sink.evaluation("near_body", k, 5, k - 1)


def test_piped_output_is_one_line_per_phase_and_no_carriage_return():
    out = io.StringIO()
    sink = ProgressSink(Console(file=out, width=200), load_profile("quick"))
    feed(sink)
    sink.close()
    text = out.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert any(line.startswith("shoulder_elbow: hand-eye samples 100/100 (") for line in lines), lines
    assert any("epoch 3: G = 0.0190 (saturates below phi = 0.02)" in line for line in lines), lines
    assert any(line.startswith("evaluation: near-body trials 5/5, 4 held") for line in lines), lines
    assert len(lines) == 6


def test_on_a_terminal_each_phase_has_its_real_total():
    out = io.StringIO()
    cfg = load_profile("quick")
    sink = ProgressSink(Console(file=out, force_terminal=True, width=200), cfg)
    feed(sink)
    tasks = {t.description.split(" ")[0]: t for t in sink.progress.tasks}
    sink.close()
    he = cfg.hand_eye
    assert tasks["hand-eye"].total == he.train_samples + he.validation_samples + he.test_samples == 100
    assert tasks["epoch"].completed == 3 and "phi" in tasks["epoch"].description
    assert tasks["near-body"].total == 5 and tasks["near-body"].completed == 5


def test_a_collecting_phase_counts_its_tries_and_their_rate():
    out = io.StringIO()
    sink = ProgressSink(Console(file=out, width=200), load_profile("quick"))
    sink.log_event("constraint wheel lifted: learning mobile_grasping (up to 400 epochs)")
    for n in range(1, 4):  # three walks that reached a toy, each after one that did not
        sink.begin_try()
        sink.begin_try()
        sink.log_scalar("samples/mobile", n)
    sink.close()
    line = next(ln for ln in out.getvalue().splitlines() if "walks that reached a toy" in ln)
    assert "walks that reached a toy 3/" in line and ", 6 tries, " in line and " tries/s (" in line
