"""Keyboard teleoperation from the terminal itself: works over SSH and without a display.

The terminal is put in cbreak mode (keys arrive one by one, unechoed; Ctrl-C still
interrupts) and read without blocking through ``select``. Every key press is one
action: presses that arrive within one control step are queued and taken one per
step, never merged (two gripper presses toggle twice, ``w`` then ``a`` is two moves).
A terminal reports presses, not releases: a motion press moves the arm along its
axis for ``hold_steps`` control steps (a new motion press replaces it), and the
terminal's key repeat keeps a held key moving. The queue holds at most
``max_backlog`` presses; beyond that the oldest motion presses are dropped (key
repeat outpaces 20 Hz), so a released key stops within a few steps.

Directions are those of the agentview camera, which looks at the robot from the
front of the table: ``w`` moves away from the camera (towards the robot's base,
-x), ``a`` to the image's left (-y), ``r`` up.
"""

from __future__ import annotations

import os
import select
import sys
from collections import deque
from dataclasses import dataclass
from typing import IO, Any, ClassVar

import numpy as np

from occbench.collectors.base import (
    DISCARD,
    KEEP,
    QUIT,
    RESET,
    DeviceError,
    DeviceInput,
    GripperToggle,
)
from occbench.protocol import EpisodeContext

# key -> (action index, sign); axis 0-2: x y z, 3-5: roll pitch yaw (base frame)
MOTION_KEYS: dict[str, tuple[int, float]] = {
    "w": (0, -1.0),
    "s": (0, +1.0),
    "a": (1, -1.0),
    "d": (1, +1.0),
    "r": (2, +1.0),
    "f": (2, -1.0),
    "j": (3, +1.0),
    "l": (3, -1.0),
    "i": (4, +1.0),
    "k": (4, -1.0),
    "u": (5, +1.0),
    "o": (5, -1.0),
    "up": (4, +1.0),
    "down": (4, -1.0),
    "left": (5, +1.0),
    "right": (5, -1.0),
}
EVENT_KEYS: dict[str, str] = {
    "enter": KEEP,
    "backspace": DISCARD,
    "x": RESET,
    "ctrl-r": RESET,
    "q": QUIT,
    "ctrl-c": QUIT,
}
GRIPPER_KEY = "space"
_NAMED = {
    " ": "space",
    "\n": "enter",
    "\r": "enter",
    "\x7f": "backspace",
    "\x08": "backspace",
    "\x12": "ctrl-r",
    "\x03": "ctrl-c",
}
_ARROWS = {"A": "up", "B": "down", "C": "right", "D": "left"}

KEY_MAP = """\
keyboard controls (directions as seen in the agentview image):
  w / s      away from / towards the camera     a / d   left / right
  r / f      up / down
  i / k      pitch (or up / down arrows)        j / l   roll
  u / o      yaw (or left / right arrows)
  space      open / close the gripper
  enter      keep the episode now               backspace  discard it
  x, ctrl-r  restart it from its init state
  q, ctrl-c  quit (the episode in progress is dropped)"""


def parse_keys(data: str) -> list[str]:
    """Key names in a chunk of terminal input (escape sequences become arrow names)."""
    keys: list[str] = []
    i = 0
    while i < len(data):
        ch = data[i]
        if ch == "\x1b":
            if data[i + 1 : i + 2] in ("[", "O") and data[i + 2 : i + 3] in _ARROWS:
                keys.append(_ARROWS[data[i + 2]])
                i += 3
                continue
            keys.append("escape")
            i += 1
            continue
        keys.append(_NAMED.get(ch, ch.lower()))
        i += 1
    return keys


class Keyboard:
    """Terminal keyboard: motion keys, space for the gripper, enter / backspace / x / q."""

    @dataclass(frozen=True)
    class Config:
        """Keyboard options.

        Attributes:
            speed: fraction of the largest step (0.05 m, 0.5 rad) a pressed key moves.
            hold_steps: control steps a key press keeps moving (covers the key repeat gap).
            max_backlog: key presses queued at most (older motion presses are dropped).
        """

        speed: float = 0.5
        hold_steps: int = 3
        max_backlog: int = 4

    paced: ClassVar[bool] = True

    def __init__(self, config: Config | None = None, *, stream: IO[Any] | int | None = None):
        self.config = config or self.Config()
        self._stream = stream
        self._fd = -1
        self._saved_mode: list[Any] | None = None
        self._held = np.zeros(6)
        self._left = np.zeros(6, dtype=np.int64)
        self._gripper = GripperToggle()
        self._queue: deque[str] = deque()

    def open(self) -> None:
        """Read keys from the stream (stdin by default); a terminal goes into cbreak mode."""
        stream = sys.stdin if self._stream is None else self._stream
        try:
            self._fd = stream if isinstance(stream, int) else stream.fileno()
        except (AttributeError, OSError, ValueError) as exc:
            raise DeviceError(f"keyboard: cannot read keys from {stream!r} ({exc})") from None
        if os.isatty(self._fd):
            import termios
            import tty

            self._saved_mode = termios.tcgetattr(self._fd)
            tty.setcbreak(self._fd)

    def usage(self) -> str:
        """The key map."""
        return KEY_MAP

    def reset(self, episode: EpisodeContext) -> None:
        """Nothing held, gripper open."""
        self._held[:] = 0.0
        self._left[:] = 0
        self._gripper.reset()
        self._queue.clear()

    def read(self) -> DeviceInput:
        """This step's key press (the oldest queued), and the motion still held from earlier."""
        self._queue.extend(self._pending_keys())
        self._trim()
        key = self._queue.popleft() if self._queue else None
        events: set[str] = set()
        if key in MOTION_KEYS:
            axis, sign = MOTION_KEYS[key]
            self._held[:] = 0.0
            self._left[:] = 0
            self._held[axis] = sign
            self._left[axis] = self.config.hold_steps
        elif key == GRIPPER_KEY:
            self._gripper.toggle()
        elif key in EVENT_KEYS:
            events.add(EVENT_KEYS[key])
        moving = self._left > 0
        action = np.zeros(7)
        action[:6] = np.where(moving, self._held * self.config.speed, 0.0)
        action[6] = self._gripper.value
        self._left[moving] -= 1
        raw = {"keys": [key] if key is not None else [], "queued": len(self._queue)}
        return DeviceInput(np.clip(action, -1.0, 1.0), frozenset(events), raw)

    def _trim(self) -> None:
        """Drop the oldest motion presses beyond ``max_backlog`` (never buttons or events)."""
        while len(self._queue) > max(1, self.config.max_backlog):
            motion = next((i for i, k in enumerate(self._queue) if k in MOTION_KEYS), None)
            if motion is None:
                return
            del self._queue[motion]

    def _pending_keys(self) -> list[str]:
        if self._fd < 0:
            raise DeviceError("keyboard: read() before open()")
        chunks: list[bytes] = []
        while select.select([self._fd], [], [], 0.0)[0]:
            data = os.read(self._fd, 1024)
            if not data:
                raise DeviceError(
                    "keyboard: the input closed (terminal or SSH session gone); "
                    "reconnect and run again with --resume"
                )
            chunks.append(data)
        return parse_keys(b"".join(chunks).decode("utf-8", errors="replace"))

    def close(self) -> None:
        """Put the terminal back the way it was."""
        if self._saved_mode is not None:
            import termios

            termios.tcsetattr(self._fd, termios.TCSADRAIN, self._saved_mode)
            self._saved_mode = None
