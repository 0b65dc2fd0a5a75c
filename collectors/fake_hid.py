"""A stand-in for hidapi that replays a recorded report stream: the SpaceMouse without hardware.

A stream file is JSON lines. An object line describes the device
(``{"product_id": 50741, "product_string": "SpaceMouse Compact"}``, first line);
every other line is one report as a list of byte values, and an empty list ``[]``
ends a control step (the device has nothing more to say until the next one).
When the stream runs out the device either stays silent (``on_end="idle"``) or
behaves as if unplugged (``on_end="unplug"``: reads raise ``OSError``).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

STREAM_END = ("idle", "unplug")


class FakeHIDDevice:
    """A ``hid.device`` that returns recorded reports, one per ``read``."""

    def __init__(self, reports: Iterable[list[int]], on_end: str = "idle") -> None:
        if on_end not in STREAM_END:
            raise ValueError(f"on_end must be one of {STREAM_END}, got {on_end!r}")
        self._reports = list(reports)
        self._next = 0
        self.on_end = on_end
        self.opened: bytes | None = None
        self.nonblocking = False
        self.closed = False

    def open_path(self, path: bytes) -> None:
        """Pretend to open the device at ``path``."""
        self.opened = path

    def set_nonblocking(self, nonblock: int) -> int:
        """Record the mode (reads never block anyway)."""
        self.nonblocking = bool(nonblock)
        return 0

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]:
        """The next recorded report (``[]`` at a step boundary or when idle)."""
        if self.opened is None or self.closed:
            raise OSError("read error: device not open")
        if self._next >= len(self._reports):
            if self.on_end == "unplug":
                raise OSError("read error")
            return []
        report = self._reports[self._next]
        self._next += 1
        return list(report[:max_length])

    def close(self) -> None:
        """Mark closed."""
        self.closed = True

    @property
    def exhausted(self) -> bool:
        """Every recorded report has been read."""
        return self._next >= len(self._reports)


class FakeHID:
    """A ``hid`` module with one recorded device (or none, or one that cannot be opened)."""

    def __init__(
        self,
        reports: Iterable[list[int]] = (),
        *,
        product_id: int = 0xC62E,
        product_string: str = "",
        on_end: str = "idle",
        present: bool = True,
        open_error: str | None = None,
        vendor_id: int | None = None,
    ) -> None:
        self.vendor_id = vendor_id  # None: the device answers whichever vendor is asked for
        self.product_id = product_id
        self.product_string = product_string
        self.present = present
        self.open_error = open_error
        self.device_handle = FakeHIDDevice(reports, on_end)

    @classmethod
    def from_file(cls, path: str | Path, **options: Any) -> FakeHID:
        """Load a recorded stream (see the module docstring); ``options`` override its header."""
        header: dict[str, Any] = {}
        reports: list[list[int]] = []
        for n, line in enumerate(Path(path).read_text().splitlines(), start=1):
            if not line.strip():
                continue
            item = json.loads(line)
            if isinstance(item, dict):
                header.update(item)
            elif isinstance(item, list) and all(isinstance(b, int) and 0 <= b < 256 for b in item):
                reports.append(item)
            else:
                raise ValueError(f"{path}:{n}: a report must be a list of byte values")
        header = {k: header[k] for k in ("product_id", "product_string") if k in header}
        return cls(reports, **{**header, **options})

    def enumerate(self, vendor_id: int = 0, product_id: int = 0) -> list[dict[str, Any]]:
        """The recorded device, if present and matching."""
        if not self.present or self.vendor_id not in (None, vendor_id) and vendor_id != 0:
            return []
        if product_id not in (0, self.product_id):
            return []
        return [
            {
                "path": b"/dev/hidraw-fake",
                "vendor_id": vendor_id if self.vendor_id is None else self.vendor_id,
                "product_id": self.product_id,
                "product_string": self.product_string,
                "interface_number": 0,
            }
        ]

    def device(self) -> FakeHIDDevice:
        """The recorded device handle (opening fails with ``open_error`` when set)."""
        if self.open_error is not None:
            return _Unopenable(self.open_error)  # type: ignore[return-value]
        return self.device_handle


class _Unopenable(FakeHIDDevice):
    def __init__(self, error: str) -> None:
        super().__init__(())
        self._error = error

    def open_path(self, path: bytes) -> None:
        raise OSError(self._error)
