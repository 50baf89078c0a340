"""The operator's console for the physical robot: the caretaker's requests as terminal prompts.

Injected into the serial robot's OperatorPlayground (``prompt``); kept apart from the drivers so a
GUI or a test can answer instead.
"""

from __future__ import annotations

import sys
from typing import TextIO

from robot_hal import HalError


class TerminalPrompt:
    """Writes each request to ``out`` (stderr: stdout may be a report) and waits for Enter on ``inp``."""

    def __init__(self, inp: TextIO | None = None, out: TextIO | None = None):
        self.inp = inp
        self.out = out

    def __call__(self, text: str) -> None:
        inp, out = self.inp or sys.stdin, self.out or sys.stderr
        out.write(f"\ncaretaker: {text}.\n  arm and wheels are held still; press Enter when done: ")
        out.flush()
        line = inp.readline()
        if not line:
            raise HalError(f"operator prompt: no answer ({getattr(inp, 'name', 'stdin')} closed) to: {text}")
