"""What a teleoperation device is to ``occbench collect``: one job, read input, return an action.

A device is a small class found by name through the entry-point group
``occbench.devices``. ``open()`` claims the hardware (or the terminal, or a port),
``reset(episode)`` is called when an episode starts (after the warm-up steps),
``read()`` is called once per 20 Hz control step and returns a ``DeviceInput``:
the 7-D action (dx, dy, dz, droll, dpitch, dyaw in [-1, 1], robosuite's OSC_POSE
deltas in the robot's base frame, then the gripper: -1 open, +1 close) and the
button events of that step. ``close()`` releases what ``open()`` claimed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from occbench.collectors.errors import DeviceError as DeviceError  # devices import it here
from occbench.protocol import GRIPPER_CLOSED, GRIPPER_OPEN, EpisodeContext

KEEP, DISCARD, RESET, QUIT = "keep", "discard", "reset", "quit"
EVENTS = frozenset({KEEP, DISCARD, RESET, QUIT})
"""Events a device may report: keep the episode now, drop it and move on to the next
init state, restart it from the same init state, end the session."""



@dataclass(frozen=True)
class DeviceInput:
    """One control step of input.

    Attributes:
        action: (7,) float64, the arm deltas and the gripper command, each in [-1, 1].
        events: a subset of ``EVENTS`` pressed during this step.
        raw: what the device itself reported (axes, keys, gizmo pose), for the raw log.
    """

    action: np.ndarray
    events: frozenset[str] = frozenset()
    raw: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        action = np.asarray(self.action, dtype=np.float64)
        if action.shape != (7,):
            raise ValueError(f"a device action must have shape (7,), got {action.shape}")
        unknown = set(self.events) - EVENTS
        if unknown:
            raise ValueError(f"unknown device events {sorted(unknown)}; known: {sorted(EVENTS)}")
        object.__setattr__(self, "action", action)
        object.__setattr__(self, "events", frozenset(self.events))


@runtime_checkable
class Device(Protocol):
    """A teleoperation device (or a stand-in for one, such as the scripted expert)."""

    paced: ClassVar[bool]
    """Whether the control loop should wait for real time (False: run as fast as it can)."""

    def open(self) -> None:
        """Claim the device; raise ``DeviceError`` saying why when it cannot."""
        ...

    def usage(self) -> str:
        """The controls, printed when the session starts."""
        ...

    def reset(self, episode: EpisodeContext) -> None:
        """An episode starts (after the warm-up steps)."""
        ...

    def read(self) -> DeviceInput:
        """This control step's action and events; never blocks."""
        ...

    def close(self) -> None:
        """Release the device; safe to call twice."""
        ...


class GripperToggle:
    """A gripper command flipped by one button: starts open at every episode."""

    def __init__(self) -> None:
        self.value = GRIPPER_OPEN

    def toggle(self) -> None:
        """Open if closed, close if open."""
        self.value = GRIPPER_OPEN if self.value == GRIPPER_CLOSED else GRIPPER_CLOSED

    def reset(self) -> None:
        """Back to open."""
        self.value = GRIPPER_OPEN


def deadzone(values: np.ndarray, threshold: float) -> np.ndarray:
    """Zero what is within ``threshold`` of rest, rescale the rest so it still reaches 1."""
    v = np.asarray(values, dtype=np.float64)
    if threshold <= 0.0:
        return v
    mag = np.clip((np.abs(v) - threshold) / (1.0 - threshold), 0.0, 1.0)
    return np.sign(v) * mag
