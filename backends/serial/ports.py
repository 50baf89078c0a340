"""The serial ports of this machine, for ``devlearn find-port``: pyserial's list, with the stable names
udev gives USB adapters under /dev/serial/by-id (the name to put in ``[serial] port``: /dev/ttyUSB0
may become /dev/ttyUSB1 after a replug), and which ports vanished between two looks."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

BY_ID = Path("/dev/serial/by-id")


@dataclass(frozen=True)
class SerialPort:
    device: str  # /dev/ttyUSB0
    by_id: str | None  # /dev/serial/by-id/usb-FTDI_..., when udev made one
    description: str = ""

    @property
    def name(self) -> str:
        """The name to configure: the by-id one when there is one (it survives replugging)."""
        return self.by_id or self.device


def _comports() -> list:
    from serial.tools import list_ports

    return list_ports.comports()


class PortFinder:
    """``lister`` returns pyserial ``ListPortInfo``-like objects (``device``, ``description``)."""

    def __init__(self, lister: Callable[[], Iterable] | None = None, by_id: Path = BY_ID):
        self.lister = lister or _comports
        self.by_id = by_id

    def _by_id_names(self) -> dict[str, str]:
        """Real device -> its /dev/serial/by-id link."""
        try:
            links = sorted(self.by_id.iterdir())
        except OSError:  # no USB serial adapter, no folder
            return {}
        return {os.path.realpath(link): str(link) for link in links}

    def ports(self) -> list[SerialPort]:
        names = self._by_id_names()
        found = [SerialPort(p.device, names.get(os.path.realpath(p.device)), p.description or "")
                 for p in self.lister()]
        return sorted(found, key=lambda p: p.device)

    @staticmethod
    def vanished(before: Iterable[SerialPort], after: Iterable[SerialPort]) -> list[SerialPort]:
        """The ports of ``before`` that ``after`` does not have (by device)."""
        still = {p.device for p in after}
        return [p for p in before if p.device not in still]
