"""The live view (status line, viser page) and whole sessions driven by keyboard and web page."""

import io
import os

import numpy as np
import pytest

from occbench.collect import CollectConfig, collect
from occbench.collect.live import NoView, StatusLine, ViserView, open_view
from occbench.collect.recorder import StepInfo
from occbench.collectors.base import DeviceInput
from occbench.collectors.keyboard import KEY_MAP, Keyboard
from occbench.collectors.web import WebDevice
from occbench.dataset import sidecar
from occbench.env import OccEnv
from occbench.protocol import WARMUP_ACTION

TASK = "scene2_bowl"
CAMS = ("agentview", "wrist")


def step_info(n=5, streak=0):
    obs = {c: np.full((128, 128, 3), 40 * i, np.uint8) for i, c in enumerate(CAMS)}
    goals = {"(On akita_black_bowl_1 plate_1)": streak > 0}
    return StepInfo(n, DeviceInput(WARMUP_ACTION), WARMUP_ACTION, obs, goals, streak, 10)


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_status_line_shows_step_streak_and_subgoals(monkeypatch):
    monkeypatch.setenv("TERM", "xterm")
    out = Terminal()
    line = StatusLine(out, every=5)
    line.on_step(step_info(4))  # not a fifth step, no streak: nothing
    line.on_step(step_info(5))
    line.on_step(step_info(6, streak=3))
    line.status("kept as episode 0")
    text = out.getvalue()
    assert text.count("\r\x1b[K") == 3
    assert "step    5  success held 0/10  -(On akita_black_bowl_1 plate_1)" in text
    assert "success held 3/10  +(On akita_black_bowl_1 plate_1)" in text
    assert text.endswith("kept as episode 0\n")


def test_open_view_picks_what_the_session_has(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert isinstance(open_view("auto", CAMS), StatusLine)
    assert isinstance(open_view("none", CAMS), NoView)
    with pytest.raises(ValueError, match="unknown live view 'tv'"):
        open_view("tv", CAMS)
    web = WebDevice(WebDevice.Config(port=8771))
    web.open()
    try:
        view = open_view("auto", CAMS, server=web.server)
        assert isinstance(view, ViserView) and view.server is web.server
        view.on_step(step_info(7, streak=2))
        assert view._images["wrist"].image[0, 0, 0] == 40
        assert "held 2/10" in view._goals.content and "On akita_black_bowl_1" in view._goals.content
        view.status("episode attempt 1")
        assert view._status.content == "episode attempt 1"
        view.close()
        assert web.server is not None  # the page is the device's: the view leaves it up
    finally:
        web.close()


@pytest.fixture(scope="module")
def env():
    e = OccEnv(TASK, cameras=(), sim_state=True)
    yield e
    e.close()


class Typist:
    """The keyboard device, with keys typed into its pipe before each read."""

    paced = False

    def __init__(self, script):
        self.read_fd, self.write_fd = os.pipe()
        self.kb = Keyboard(stream=self.read_fd)
        self.script, self.n = script, 0

    def open(self):
        self.kb.open()

    def usage(self):
        return self.kb.usage()

    def reset(self, episode):
        self.kb.reset(episode)

    def read(self):
        keys = self.script(self.n)
        self.n += 1
        if keys:
            os.write(self.write_fd, keys)
        return self.kb.read()

    def close(self):
        self.kb.close()


def test_keyboard_session_keep_discard_quit(env, tmp_path):
    # episode 1: 4 steps up, enter (kept); episode 2: backspace (discarded) after 2 steps;
    # episode 3: q (quit)
    plan = {4: b"\n", 7: b"\x7f", 8: b"q"}
    typist = Typist(lambda n: plan.get(n, b"r"))
    out = io.StringIO()
    summary = collect(
        CollectConfig(
            task=TASK,
            out=tmp_path / "kb",
            device="keyboard",
            episodes=5,
            view="none",
            realtime=False,
        ),
        env=env,
        device=typist,
        stream=out,
    )
    assert KEY_MAP in out.getvalue()  # the key map is printed when the session starts
    assert (summary.kept, summary.discarded, summary.attempts) == (1, 1, 3)
    (record,) = sidecar.read_episodes(tmp_path / "kb")
    assert (record["length"], record["init_index"], record["outcome"]) == (4, 0, "kept")
    assert record["device"] == "keyboard" and record["success"] is False


def test_web_session_restart_then_keep(env, tmp_path):
    web = WebDevice(WebDevice.Config(port=8772, wait_for_client=False, wait_for_input=False))

    class Clicker:
        paced = False

        def __init__(self):
            self.n = 0

        def open(self):
            web.open()
            self.server = web.server

        def usage(self):
            return web.usage()

        def reset(self, episode):
            web.reset(episode)

        def read(self):
            self.n += 1
            if self.n in (3, 6):
                web.press("reset" if self.n == 3 else "keep")
            return web.read()

        def close(self):
            web.close()

    out = io.StringIO()
    summary = collect(
        CollectConfig(task=TASK, out=tmp_path / "web", device="web", view="auto", realtime=False),
        env=env,
        device=Clicker(),
        stream=out,
    )
    assert "web: open http://127.0.0.1:" in out.getvalue()
    assert (summary.kept, summary.restarted, summary.attempts) == (1, 1, 2)
    (record,) = sidecar.read_episodes(tmp_path / "web")
    assert (record["length"], record["init_index"]) == (2, 0)  # restarted: same init state
