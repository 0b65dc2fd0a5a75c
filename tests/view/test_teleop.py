"""The web teleop page: the scene in 3D posed live, no stepping without a tab or input, tabs."""

import threading

import numpy as np
import pytest

from occbench.collect.live import ViserView, open_view
from occbench.collect.recorder import EpisodeStart, RecorderConfig, record_episode
from occbench.collectors.base import DeviceInput
from occbench.collectors.web import WebDevice
from occbench.env import OccEnv

from .viser_client import ViserClient

CAMS = ("agentview", "wrist")


@pytest.fixture(scope="module")
def env():
    e = OccEnv("scene2_bowl", cameras=(), sim_state=True, image_size=64)
    yield e
    e.close()


class Pusher:
    """Moves the arm up every step; nothing to open."""

    paced = False

    def open(self):
        pass

    def usage(self):
        return ""

    def reset(self, episode):
        pass

    def read(self):
        return DeviceInput(np.array([0, 0, 1.0, 0, 0, 0, -1.0]))

    def close(self):
        pass


def test_live_page_poses_the_robot_every_step(env):
    view = open_view("web", CAMS, port=8640, env=env)
    assert isinstance(view, ViserView) and view.drawing is not None
    try:
        names = view.drawing.node_names
        for obj in ("akita_black_bowl_1_main", "plate_1_main", "robot0_link7"):
            assert f"/scene/{obj}" in names
        config = RecorderConfig(realtime=False, max_steps=4, keep_timeouts=True, cameras=CAMS)
        record_episode(env, Pusher(), "scene2_bowl", EpisodeStart(init_index=0), config, (view,))
        link7 = env.model.body("robot0_link7").id
        # the page shows the state the episode ended in, not the one it started from
        assert np.allclose(view.drawing.body_handles[link7].position, env.data.xpos[link7])
        assert "step 4" in view._goals.content
        assert "(On akita_black_bowl_1 plate_1)" in view._goals.content
    finally:
        view.close()


def test_web_device_does_not_step_before_a_tab_connects(env):
    web = WebDevice(WebDevice.Config(port=8650))
    web.open()
    try:
        from occbench.collectors.base import EpisodeContext

        env.reset(options={"init_state": 0})
        web.reset(EpisodeContext("scene2_bowl", env.problem, env.scene_view()))
        done = threading.Event()
        threading.Thread(target=lambda: (web.read(), done.set()), daemon=True).start()
        assert not done.wait(0.5)  # no tab: the loop is held
        tab = ViserClient(web.server.get_port())
        assert not done.wait(1.0)  # a tab, but an idle one: still held
        web.run_box.value = True  # what ticking "Run" in the page does
        assert done.wait(5.0)  # run mode: the step goes ahead
        tab.close()
    finally:
        web.close()


def test_a_second_tab_and_a_reload_get_the_whole_scene(env):
    view = ViserView(CAMS, port=8660, env=env)
    try:
        first = ViserClient(view.server.get_port())
        first.settle()
        config = RecorderConfig(realtime=False, max_steps=3, keep_timeouts=True, cameras=CAMS)
        record_episode(env, Pusher(), "scene2_bowl", EpisodeStart(init_index=0), config, (view,))
        first.settle()
        second = ViserClient(view.server.get_port())  # another tab, after the episode ran
        second.settle()
        first.close()
        reload = ViserClient(view.server.get_port())  # the first tab reloaded
        reload.settle()
        # each late tab gets the scene (meshes dominate the bytes), not an empty page
        for tab in (second, reload):
            assert tab.bytes > 0.8 * first.bytes / 2, (tab.bytes, first.bytes)
        assert len(view.server.get_clients()) == 2
        second.close()
        reload.close()
    finally:
        view.close()
