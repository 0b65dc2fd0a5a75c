"""3Dconnexion SpaceMouse through hidapi (the ``hid`` module of the ``hidapi`` package).

Reports, by their first byte: 1 carries translation (three little-endian int16 at
bytes 1-6) and, on most models, rotation too (bytes 7-12, a 13-byte report); the
SpaceMouse Compact sends rotation in a separate report 2; report 3 carries the
buttons (bit 0 left, bit 1 right). Raw values / 350, clipped to [-1, 1].

Axes: the device reports x right, y towards the operator, z down (a right-handed
frame; inferred). The mapping below assumes the operator faces the robot, as the
agentview camera does: pushing the cap away moves the gripper towards the robot's
base (-x), right moves it to the image's right (+y), lifting moves it up.
Buttons: left toggles the gripper, right restarts the episode, both discard it.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Protocol

import numpy as np

from occbench.collectors.base import (
    DISCARD,
    QUIT,
    RESET,
    DeviceError,
    DeviceInput,
    GripperToggle,
    deadzone,
)
from occbench.protocol import EpisodeContext

VENDOR_ID = 0x256F  # 3Dconnexion (9583)
MODELS: dict[int, str] = {
    0xC62E: "SpaceMouse Wireless (cable)",  # 50734
    0xC62F: "SpaceMouse Wireless (receiver)",  # 50735
    0xC631: "SpaceMouse Pro Wireless (cable)",  # 50737
    0xC632: "SpaceMouse Pro Wireless (receiver)",  # 50738
    0xC633: "SpaceMouse Enterprise",  # 50739
    0xC635: "SpaceMouse Compact",  # 50741
    0xC652: "3Dconnexion Universal Receiver",  # 50770
}
TWO_REPORT_MODELS = frozenset({0xC635})
AXIS_SCALE = 350.0
MAX_REPORTS_PER_STEP = 64
# robot axis <- (device axis, sign); device axes 0-2 translation x y z, 3-5 rotation
PANDA_FROM_DEVICE: tuple[tuple[int, float], ...] = (
    (1, +1.0),
    (0, +1.0),
    (2, -1.0),
    (4, +1.0),
    (3, +1.0),
    (5, -1.0),
)
UDEV_RULE = 'KERNEL=="hidraw*", ATTRS{idVendor}=="256f", MODE="0666"'
UDEV_USB_RULE = 'SUBSYSTEM=="usb", ATTRS{idVendor}=="256f", MODE="0666"'
UDEV_HINT = (
    f"on Linux, allow access with a udev rule: printf '%s\\n' '{UDEV_RULE}' '{UDEV_USB_RULE}' "
    "| sudo tee /etc/udev/rules.d/99-spacemouse.rules && sudo udevadm control --reload-rules "
    "&& sudo udevadm trigger, then unplug and replug the SpaceMouse"
)


class HidDevice(Protocol):
    """The part of ``hid.device`` occbench uses (``FakeHID`` provides the same)."""

    def open_path(self, path: bytes) -> None:
        """Open the device at a path from ``enumerate``."""
        ...

    def set_nonblocking(self, nonblock: int) -> Any:
        """Make ``read`` return at once."""
        ...

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]:
        """One report, or an empty list when none is waiting."""
        ...

    def close(self) -> None:
        """Release the device."""
        ...


class HidBackend(Protocol):
    """The part of the ``hid`` module occbench uses."""

    def enumerate(self, vendor_id: int = 0, product_id: int = 0) -> list[dict[str, Any]]:
        """The HID devices present, as dicts (path, vendor_id, product_id, ...)."""
        ...

    def device(self) -> HidDevice:
        """A new, unopened device handle."""
        ...


def model_name(product_id: int) -> str:
    """The model's name, or its USB id."""
    return MODELS.get(product_id, f"3Dconnexion device 256f:{product_id:04x}")


def spacenavd_pids(proc: Path = Path("/proc")) -> list[int]:
    """Process ids of a running spacenavd (it holds the SpaceMouse while it runs)."""
    pids = []
    for comm in proc.glob("[0-9]*/comm"):
        try:
            if comm.read_text().strip() == "spacenavd":
                pids.append(int(comm.parent.name))
        except (OSError, ValueError):
            continue
    return sorted(pids)


def _spacenavd_hint(proc: Path) -> str:
    pids = spacenavd_pids(proc)
    if not pids:
        return ""
    return (
        f"spacenavd (pid {', '.join(map(str, pids))}) is running and holds the device: "
        "stop it with `sudo systemctl stop spacenavd` (or `sudo pkill -x spacenavd`); "
    )


class ReportDecoder:
    """Turns raw HID reports into the latest six axes and the button presses since last asked."""

    def __init__(self, two_reports: bool) -> None:
        self.two_reports = two_reports
        self.axes = np.zeros(6)
        self.buttons = 0
        self.pressed = 0
        self.chord = False

    def feed(self, report: list[int]) -> None:
        """Update from one report; unknown reports are ignored."""
        if not report:
            return
        kind, body = report[0], bytes(report[1:])
        if kind == 1 and len(body) >= 6:
            self.axes[0:3] = self._axes(body[0:6])
            if not self.two_reports and len(body) >= 12:
                self.axes[3:6] = self._axes(body[6:12])
        elif kind == 2 and len(body) >= 6:
            self.axes[3:6] = self._axes(body[0:6])
        elif kind == 3 and body:
            now = body[0] & 3
            new = now & ~self.buttons
            self.pressed |= new
            self.chord |= bool(new) and now == 3
            self.buttons = now

    def take_presses(self) -> tuple[int, bool]:
        """Buttons pressed since the last call (bit 0 left, bit 1 right), and whether both were
        down together; forgets them."""
        out = (self.pressed, self.chord)
        self.pressed, self.chord = 0, False
        return out

    @staticmethod
    def _axes(six: bytes) -> np.ndarray:
        return np.clip(np.array(struct.unpack("<3h", six)) / AXIS_SCALE, -1.0, 1.0)


class SpaceMouse:
    """A 3Dconnexion SpaceMouse: six axes to the arm, left button gripper, right restart."""

    @dataclass(frozen=True)
    class Config:
        """SpaceMouse options.

        Attributes:
            product_id: open this model (USB product id); None: the first 3Dconnexion
                device found, known models first.
            deadzone: fraction of full deflection treated as rest.
            translation_gain: scale of the translation axes before clipping.
            rotation_gain: scale of the rotation axes before clipping.
            replay: a recorded report stream (``FakeHID`` JSON lines) to play instead of
                the hardware: a dry run without a device; the session ends with the stream.
        """

        product_id: int | None = None
        deadzone: float = 0.1
        translation_gain: float = 1.0
        rotation_gain: float = 1.0
        replay: str | None = None

    paced: ClassVar[bool] = True

    def __init__(
        self,
        config: Config | None = None,
        *,
        backend: HidBackend | None = None,
        proc: Path = Path("/proc"),
    ) -> None:
        self.config = config or self.Config()
        self._backend = backend
        self._proc = proc
        self._device: HidDevice | None = None
        self.product_id: int | None = None
        self._decoder = ReportDecoder(two_reports=False)
        self._gripper = GripperToggle()

    def open(self) -> None:
        """Find and open the device, or raise ``DeviceError`` saying why and what to do."""
        backend = self._backend
        if backend is None and self.config.replay:
            from occbench.collectors.fake_hid import FakeHID

            try:
                backend = FakeHID.from_file(self.config.replay)
            except (OSError, ValueError) as exc:
                raise DeviceError(
                    f"spacemouse: cannot replay {self.config.replay}: {exc}"
                ) from None
        if backend is None:
            try:
                import hid
            except ImportError as exc:
                raise DeviceError(
                    f"spacemouse: the hidapi package is missing ({exc}); "
                    "pip install hidapi (not the package named 'hid')"
                ) from None
            backend = hid
        found = [d for d in backend.enumerate(VENDOR_ID, 0) if d.get("vendor_id") == VENDOR_ID]
        if self.config.product_id is not None:
            found = [d for d in found if d.get("product_id") == self.config.product_id]
        if not found:
            wanted = (
                model_name(self.config.product_id)
                if self.config.product_id is not None
                else "3Dconnexion SpaceMouse"
            )
            raise DeviceError(
                f"spacemouse: no {wanted} found (USB vendor 256f); plug it in; if `lsusb` "
                f"lists it, hidapi cannot see it: {_spacenavd_hint(self._proc)}{UDEV_HINT}"
            )
        found.sort(key=lambda d: (d.get("product_id") not in MODELS, d.get("interface_number", 0)))
        info = found[0]
        pid = int(info["product_id"])
        device = backend.device()
        try:
            device.open_path(info["path"])
            device.set_nonblocking(1)
        except OSError as exc:
            raise DeviceError(
                f"spacemouse: cannot open {model_name(pid)} at {info['path']!r} ({exc}): "
                f"{_spacenavd_hint(self._proc)}{UDEV_HINT}"
            ) from None
        self._device = device
        self.product_id = pid
        self._decoder = ReportDecoder(two_reports=pid in TWO_REPORT_MODELS)

    def usage(self) -> str:
        """The controls."""
        name = model_name(self.product_id) if self.product_id is not None else "SpaceMouse"
        return (
            f"{name}: push / tilt / twist the cap to move the gripper (as seen in the "
            "agentview image); left button: open / close the gripper; right button: restart "
            "the episode; both buttons: discard it; Ctrl-C: quit"
        )

    def reset(self, episode: EpisodeContext) -> None:
        """Gripper open; the axes keep their last reading (the cap may be held)."""
        self._gripper.reset()

    def read(self) -> DeviceInput:
        """Drain the reports that arrived since the last step; map the latest axes."""
        if self._device is None:
            raise DeviceError("spacemouse: read() before open()")
        count = 0
        for _ in range(MAX_REPORTS_PER_STEP):
            try:
                report = self._device.read(13)
            except OSError as exc:
                raise DeviceError(
                    f"spacemouse: {model_name(self.product_id or 0)} stopped answering ({exc}): "
                    "it was unplugged or lost power; plug it back in and run again with --resume"
                ) from None
            if not report:
                break
            count += 1
            self._decoder.feed(list(report))
        events = self._events()  # first: a gripper press changes this step's action
        if self.config.replay and getattr(self._device, "exhausted", False):
            events |= {QUIT}
        raw = {"axes": self._decoder.axes.tolist(), "buttons": self._decoder.buttons}
        return DeviceInput(self._action(), events, {**raw, "reports": count})

    def _action(self) -> np.ndarray:
        axes = deadzone(self._decoder.axes, self.config.deadzone)
        action = np.zeros(7)
        for i, (src, sign) in enumerate(PANDA_FROM_DEVICE):
            gain = self.config.translation_gain if i < 3 else self.config.rotation_gain
            action[i] = sign * gain * axes[src]
        action[6] = self._gripper.value
        return np.clip(action, -1.0, 1.0)

    def _events(self) -> frozenset[str]:
        pressed, chord = self._decoder.take_presses()
        if chord:
            return frozenset({DISCARD})
        if pressed & 1:
            self._gripper.toggle()
        return frozenset({RESET}) if pressed & 2 else frozenset()

    def close(self) -> None:
        """Close the HID handle."""
        if self._device is not None:
            try:
                self._device.close()
            finally:
                self._device = None
