"""The driver's progress lines: runs done of total, failures, and an ETA from the runs' own wall time."""

from __future__ import annotations

import sys
import time


def _duration(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


class ExperimentProgress:
    def __init__(self, total: int, done_before: int, slots: int, stream=None):
        self.total = total
        self.done = done_before
        self.failed = 0
        self.slots = slots
        self.stream = stream or sys.stderr
        self.t0 = time.monotonic()
        self.walls: list[float] = []
        self.running: dict[str, float] = {}  # run id -> when it was sent

    def say(self, text: str) -> None:
        print(text, file=self.stream, flush=True)

    def eta(self) -> str:
        left = self.total - self.done - self.failed
        if not left:
            return "0m00s"
        if not self.walls:
            return "unknown"
        mean = sum(self.walls) / len(self.walls)
        # The runs going now are partly done: count what they have left, at the mean run's length.
        now = time.monotonic()
        done_part = sum(min(now - t, mean) for t in self.running.values())
        return _duration(max(0.0, left * mean - done_part) / max(1, min(self.slots, left)))

    def started(self, run_id: str) -> None:
        self.running[run_id] = time.monotonic()

    def checkpoint(self, run_id: str, stage: int | None) -> None:
        if stage is not None:
            self.say(f"    {run_id}: stage {stage + 1} done, checkpoint saved")

    def result(self, run_id: str, item: dict) -> None:
        self.running.pop(run_id, None)
        if item["kind"] == "finished":
            self.done += 1
            what = f"finished in {_duration(item['wall_s'])}"
        else:
            self.failed += 1
            what = f"FAILED: {item['error']}"
        if item["kind"] == "finished":  # a failure's time says nothing of a run's length
            self.walls.append(item["wall_s"])
        self.say(f"[{self.done}/{self.total} done, {self.failed} failed, ETA {self.eta()}] {run_id} {what}")
