"""The episode loop: kept once success has held, discard, restart, quit, keep, timeouts, pacing."""

import os

import numpy as np
import pytest

from occbench.collect.recorder import (
    DISCARDED,
    KEPT,
    QUITTED,
    RESTARTED,
    TIMED_OUT,
    EpisodeStart,
    Pacer,
    RecorderConfig,
    record_episode,
)
from occbench.collectors.base import DeviceInput
from occbench.collectors.fake_hid import FakeHID
from occbench.collectors.keyboard import Keyboard
from occbench.collectors.scripted import ScriptedDevice
from occbench.collectors.spacemouse import SpaceMouse
from occbench.collectors.web import WebDevice
from occbench.env import OccEnv
from occbench.protocol import WARMUP_ACTION

TASK = "scene2_bowl"
FAST = RecorderConfig(realtime=False)


class EventsAt:
    """A device that holds still and presses ``event`` at read number ``at``."""

    paced = False

    def __init__(self, event: str | None = None, at: int = 0, action=WARMUP_ACTION):
        self.event, self.at, self.action, self.reads = event, at, np.asarray(action), 0

    def open(self):
        pass

    def usage(self):
        return ""

    def reset(self, episode):
        self.reads = 0
        self.episode = episode

    def read(self):
        events = frozenset({self.event}) if self.event and self.reads == self.at else frozenset()
        self.reads += 1
        return DeviceInput(self.action, events)

    def close(self):
        pass


class Steps:
    """A step sink that keeps what it saw."""

    def __init__(self):
        self.seen = []

    def on_step(self, step):
        self.seen.append((step.step, step.streak, dict(step.subgoals)))


@pytest.fixture(scope="module")
def env():
    e = OccEnv(TASK, cameras=(), sim_state=True)
    yield e
    e.close()


def test_scripted_episode_is_kept_once_success_held_ten_steps(env):
    sink = Steps()
    ep = record_episode(env, ScriptedDevice(), TASK, EpisodeStart(init_index=0), FAST, (sink,))
    n = len(ep)
    assert ep.outcome == KEPT and ep.success and 60 < n < 180
    assert ep.frame_success[-9:].all() and not ep.frame_success[-10]
    assert [s[1] for s in sink.seen[-10:]] == list(range(1, 11))
    assert len(sink.seen) == n and sink.seen[-1][2] == ep.subgoals
    assert ep.images["agentview"].shape == (n, 128, 128, 3) and ep.images["wrist"].dtype == np.uint8
    assert ep.state.shape == (n, 8) and ep.sim_state.shape == (n, len(env.get_state()))
    # the executed actions are float32 values: storing them as float32 loses nothing
    assert np.array_equal(ep.action.astype(np.float32).astype(np.float64), ep.action)
    assert not np.array_equal(ep.final_state, ep.sim_state[-1])


@pytest.mark.parametrize(
    "event,at,outcome,frames",
    [
        ("discard", 3, DISCARDED, 3),
        ("reset", 2, RESTARTED, 2),
        ("quit", 0, QUITTED, 0),
        ("keep", 4, KEPT, 4),
    ],
)
def test_operator_events_end_the_episode(env, event, at, outcome, frames):
    ep = record_episode(env, EventsAt(event, at), TASK, EpisodeStart(init_index=1), FAST)
    assert (ep.outcome, len(ep)) == (outcome, frames)
    assert ep.success is False


def test_keep_before_any_frame_is_ignored_and_timeouts(env):
    config = RecorderConfig(realtime=False, max_steps=5)
    ep = record_episode(env, EventsAt("keep", 0), TASK, EpisodeStart(seed=3), config)
    assert (ep.outcome, len(ep), ep.start.seed) == (TIMED_OUT, 5, 3)
    keep = RecorderConfig(realtime=False, max_steps=5, keep_timeouts=True)
    assert record_episode(env, EventsAt(), TASK, EpisodeStart(seed=3), keep).outcome == KEPT


def test_same_start_same_first_frame(env):
    a = record_episode(env, EventsAt("keep", 2), TASK, EpisodeStart(init_index=2), FAST)
    b = record_episode(env, EventsAt("keep", 2), TASK, EpisodeStart(init_index=2), FAST)
    assert np.array_equal(a.sim_state, b.sim_state)
    assert np.array_equal(a.images["agentview"], b.images["agentview"])


def test_pacer_holds_the_rate_without_rushing_after_a_late_step():
    now = [0.0]
    slept = []

    def sleep(s):
        slept.append(round(s, 6))
        now[0] += s

    pacer = Pacer(20.0, True, clock=lambda: now[0], sleep=sleep)
    now[0] += 0.01
    pacer.wait()
    now[0] += 0.08  # a late step
    pacer.wait()
    now[0] += 0.02
    pacer.wait()
    assert slept == [0.04, 0.03] and pacer.late == 1
    unpaced = Pacer(20.0, False, clock=lambda: now[0], sleep=sleep)
    unpaced.wait()
    assert len(slept) == 2


# -- each device driving a real episode through its fake input -------------------------


def test_keyboard_drives_the_arm(env):
    read_fd, write_fd = os.pipe()
    kb = Keyboard(Keyboard.Config(speed=1.0, hold_steps=1), stream=read_fd)
    kb.open()

    class Typist:
        paced = False

        def __init__(self):
            self.n = 0

        def reset(self, episode):
            self.view = episode.view
            self.z0 = episode.view.eef_pos[2]
            kb.reset(episode)

        def read(self):
            self.n += 1
            os.write(write_fd, b"r" if self.n <= 6 else b"\n")
            return kb.read()

    typist = Typist()
    ep = record_episode(env, typist, TASK, EpisodeStart(init_index=0), FAST)
    kb.close()
    os.close(read_fd)
    os.close(write_fd)
    assert (ep.outcome, len(ep)) == (KEPT, 6)
    assert np.all(ep.action[:, 2] == 1.0)
    assert ep.state[-1, 2] - ep.state[0, 2] > 0.03  # the gripper went up


def test_spacemouse_stream_drives_the_arm(env):
    mouse = SpaceMouse(backend=FakeHID.from_file("tests/data/hid/compact.jsonl"))
    mouse.open()
    ep = record_episode(env, mouse, TASK, EpisodeStart(init_index=0), FAST)
    assert (ep.outcome, len(ep)) == (RESTARTED, 5)  # the right button at the sixth step
    assert ep.action[0, 0] == 1.0 and ep.state[1, 0] > ep.state[0, 0]  # +x moved +x
    assert ep.action[2, 6] == 1.0 and ep.action[4, 2] == -1.0


def test_web_gizmo_drives_the_arm(env):
    web = WebDevice(WebDevice.Config(port=8766, wait_for_client=False, wait_for_input=False))
    web.open()

    class Dragger:
        paced = False

        def reset(self, episode):
            web.reset(episode)
            self.n = 0
            pos = episode.view.eef_pos
            quat = web._gizmo.wxyz
            web.set_target(pos + [0.0, 0.1, 0.0], quat)  # 10 cm to the image's right

        def read(self):
            self.n += 1
            if self.n == 8:
                web.press("keep")
            return web.read()

    try:
        ep = record_episode(env, Dragger(), TASK, EpisodeStart(init_index=0), FAST)
    finally:
        web.close()
    assert (ep.outcome, len(ep)) == (KEPT, 7)
    assert np.allclose(ep.action[0, :3], [0, 1, 0], atol=0.1)
    assert ep.state[-1, 1] - ep.state[0, 1] > 0.03  # towards the gizmo
    assert np.all(np.diff(ep.state[:, 1]) >= 0)
