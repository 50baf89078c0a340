"""Terminal progress for a run: a telemetry subscriber that shows one phase at a time.

A phase with a known size (samples M/N, walks M/N, evaluation trials M/N) gets a bar with its
total and an ETA; epochs show the current G(i) against the saturation threshold phi (how many
epochs a stage will take is what LCAS finds out, so there is no bar for it). LCAS events are printed
as they happen. On a terminal the bars redraw in place; piped to a file there are no bars, only
one line per finished phase and the events, so the file holds no carriage-return runs.
"""

from __future__ import annotations

import time

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeRemainingColumn

from devlearn.recording.telemetry import Level, Sink
from devlearn.runs.profile import LearnerConfig


class ProgressSink(Sink):
    def __init__(self, console: Console | None = None, cfg: LearnerConfig | None = None,
                 live: bool | None = None):
        self.console = console or Console(stderr=True)
        self.live = self.console.is_terminal if live is None else live
        self.phi = cfg.lcas.phi if cfg is not None else None
        # What each collecting phase is counted against.
        self.totals: dict[str, int] = {}
        if cfg is not None:
            self.totals = {pool: (c := getattr(cfg, pool)).train_samples + c.validation_samples + c.test_samples
                           for pool in ("hand_eye", "near_body")}
            self.totals["mobile"] = cfg.mobile.train_walks + cfg.mobile.validation_walks + cfg.mobile.test_walks
        self.stage = ""
        self._epochs = 0
        self._phase: str | None = None
        self._line = ""  # the phase's last state, printed when it ends (piped output)
        self._started = 0.0
        self._mark = time.monotonic()  # when the last phase ended or the last event came
        self._tries = self._tries_at_mark = 0  # tries begun (every body's, with a fleet), and at the mark
        self._task: TaskID | None = None
        self.progress = Progress(TextColumn("[bold]{task.fields[stage]:<18}"), TextColumn("{task.description}"),
                                 BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(), console=self.console,
                                 transient=False)
        if self.live:
            self.progress.start()

    # -- phases ----------------------------------------------------------------------------------
    def _enter(self, phase: str, total: int | None, stage: str | None = None) -> None:
        if phase == self._phase:
            return
        self._finish()
        self.stage = stage or self.stage
        # A phase is first heard of when its first item is done: it began when the last one ended.
        self._phase, self._started = phase, self._mark
        if self.live:
            self._task = self.progress.add_task("", total=total, stage=self.stage)

    def _update(self, description: str, completed: int | None = None) -> None:
        self._line = description
        if self.live and self._task is not None:
            self.progress.update(self._task, description=description,
                                 **({} if completed is None else {"completed": completed}))

    def _finish(self) -> None:
        if self._phase is None:
            return
        if self.live and self._task is not None:
            task = self.progress.tasks[self._task]
            if task.total is None:  # an epochs phase: its line stays as it ended, without a bar
                self.progress.update(self._task, total=task.completed or 1, completed=task.completed or 1)
        else:
            self.console.print(f"{self.stage or 'run'}: {self._line} ({time.monotonic() - self._started:.1f} s)",
                               highlight=False, soft_wrap=True)
        self._phase, self._task = None, None
        self._mark, self._tries_at_mark = time.monotonic(), self._tries

    # -- records ---------------------------------------------------------------------------------
    def log_scalar(self, path: str, value: float) -> None:
        parts = path.split("/")
        if parts[0] == "lcas" and parts[-1] == "G":
            self._enter(f"epochs {parts[1]}", None)
            self._epochs += 1
            phi = f" (saturates below phi = {self.phi:g})" if self.phi is not None else ""
            self._update(f"epoch {self._epochs}: G = {value:.4f}{phi}", completed=self._epochs)
        elif parts[0] == "samples" and len(parts) == 2:
            pool = parts[1]
            total = self.totals.get(pool)
            what = "walks that reached a toy" if pool == "mobile" else f"{pool.replace('_', '-')} samples"
            self._enter(f"samples {pool}", total)
            tries = self._tries - self._tries_at_mark
            rate = tries / max(time.monotonic() - self._started, 1e-9)
            self._update(f"{what} {int(value)}/{total if total else '?'}"
                         + (f", {tries} tries, {rate:.2f} tries/s" if tries else ""), completed=int(value))

    def begin_try(self) -> None:
        self._tries += 1

    def evaluation(self, game: str, k: int, n: int, held: int) -> None:
        """The evaluation's progress callback: trial ``k`` of ``n`` of ``game`` done, ``held`` held so far."""
        self._enter(f"evaluation {game}", n, stage="evaluation")
        self._update(f"{game.replace('_', '-')} trials {k}/{n}, {held} held", completed=k)

    def log_event(self, text: str, level: Level = "INFO") -> None:
        self._finish()  # an event closes the phase it reports on (or that it interrupts)
        if text.startswith("constraint "):
            self.stage = text.split()[1]
            self._epochs = 0
        self._mark, self._tries_at_mark = time.monotonic(), self._tries
        style = {"WARN": "yellow", "ERROR": "red"}.get(level, "cyan")
        self.console.print(f"[{style}]{text}[/]", highlight=False, soft_wrap=True)

    def close(self) -> None:
        self._finish()
        if self.live:
            self.progress.stop()
