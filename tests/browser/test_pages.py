"""The pages people look at, loaded in a real browser (headless Chromium).

Each test keeps its screenshot under ``out/browser/`` (the path is printed) and checks
what a person would: the 3D canvas shows the scene (many colours where the scene is
drawn, the critical cue in its highlight colour), the scene's objects are listed on
the page, and a click on the teleop page's button reaches the recorder (the stored
episode's gripper command changes, the episode is kept). The teleop session's test
(issue 27.5) checks that an idle tab adds no steps, that a long episode is kept with
the page saying so, that a failed save says where the frames are, and that the page
names and highlights the critical cue.
"""

from __future__ import annotations

import html
import re
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from chromium import INSTALL_HINT, Chromium, find_chromium  # noqa: E402

from occbench.collectors.web import WebDevice  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SHOTS = REPO / "out" / "browser"
OBJECTS = ("akita_black_bowl_1", "plate_1", "plate_2", "wooden_cabinet_1")
PANEL_X = 900  # viser's control panel starts about here at 1280 px; the canvas is left of it


@pytest.fixture(scope="module")
def browser():
    binary = find_chromium()
    if binary is None:
        pytest.skip(INSTALL_HINT)
    chromium = Chromium(binary)
    yield chromium
    chromium.close()


def shot(browser: Chromium, name: str) -> np.ndarray:
    path = SHOTS / f"{name}.png"
    image = browser.screenshot(path)
    print(f"screenshot: {path}")
    return image


def canvas_region(image: np.ndarray) -> np.ndarray:
    """The 3D canvas below the top-left notice and left of the control panel."""
    return image[200:, :PANEL_X]


def colours(region: np.ndarray) -> int:
    return len(np.unique(region.reshape(-1, 3), axis=0))


def highlighted_pixels(region: np.ndarray) -> int:
    """Pixels in the critical cue's magenta (shaded: red and blue high, green low)."""
    r, g, b = (region[..., i].astype(int) for i in range(3))
    return int(((r > 170) & (g < 110) & (b > 100) & (r - g > 90)).sum())


def wait_for_drawing(browser: Chromium, name: str, timeout_s: float = 120.0) -> np.ndarray:
    """Screenshots until the canvas is drawn and still.

    The page fades in from white over seconds (longer with WebGL in software on a busy
    machine): wait for contrast (pixel spread) and two equal screenshots in a row.
    """
    end = time.monotonic() + timeout_s
    last = None
    while True:
        image = shot(browser, name)
        region = canvas_region(image).astype(np.int16)
        still = last is not None and np.abs(region - last).mean() < 0.5
        if (still and region.std() > 15) or time.monotonic() > end:
            return image
        last = region
        time.sleep(2.0)


def tick_run(browser: Chromium, timeout_s: float = 120.0) -> None:
    """Tick the teleop page's "Run" box until the page says it is stepping."""
    # the session waits for the operator: the page is whole and its controls reach the server
    browser.wait_for("document.body.innerText.includes('paused: drag the gizmo')", timeout_s)
    end = time.monotonic() + timeout_s
    while "stepping" not in browser.text():
        browser.set_checkbox("Run (step without input)", False)  # a click the page dropped
        browser.set_checkbox("Run (step without input)", True)
        assert time.monotonic() < end, "the page never started stepping"
        time.sleep(2.0)


def wait_for_client(server, timeout_s: float = 60.0) -> None:
    end = time.monotonic() + timeout_s
    while not server.get_clients():
        assert time.monotonic() < end, "the page never connected to its server"
        time.sleep(0.1)


def serve_in_thread(make):
    """Build, run and close a page in one thread (its GL context lives there); the page."""
    made: dict = {}
    ready = threading.Event()

    def body() -> None:
        try:
            made["page"] = page = make()
        finally:
            ready.set()
        try:
            page.run()
        finally:
            page.close()

    threading.Thread(target=body, daemon=True).start()
    ready.wait(120)
    assert "page" in made, "the page could not be built"
    return made["page"]


@pytest.mark.slow  # about 30-40 s: the viewer in software WebGL (the leaderboard page is default)
def test_viewer_page_draws_the_scene_with_the_cue_and_lists_objects(browser):
    from occbench.view.task import TaskViewer

    viewer = serve_in_thread(lambda: TaskViewer("scene2_bowl", port=8710))
    try:
        browser.goto(viewer.url)
        wait_for_client(viewer.server)
        text = browser.wait_for(
            "document.body.innerText.includes('Visible fraction') && document.body.innerText"
        )
        for obj in OBJECTS:
            assert obj in text
        assert "plate_1" in text and "ring_120" in text
        image = wait_for_drawing(browser, "viewer_scene2_bowl")
        region = canvas_region(image)
        assert colours(region) > 300 and region.std() > 15, "the 3D canvas is blank"
        assert highlighted_pixels(region) > 30, "the critical cue is not drawn highlighted"
        browser.click_button("Step expert")
        end = time.monotonic() + 20
        while viewer.step_count < 1 and time.monotonic() < end:
            time.sleep(0.1)
        assert viewer.step_count == 1  # the click reached the page's simulation
    finally:
        viewer.stop()


@pytest.mark.slow  # about 45 s: a live session at 20 Hz and WebGL in software
def test_teleop_page_shows_the_scene_and_a_click_reaches_the_recorder(browser, tmp_path):
    from occbench.collect.session import CollectConfig, collect
    from occbench.dataset.sidecar import read_episodes
    from occbench.replay.source import Source

    config = CollectConfig(
        task="scene2_bowl",
        out=tmp_path / "web",
        device="web",
        episodes=1,
        device_options={"port": "8720"},
        image_size=64,
    )
    result: dict = {}

    def run() -> None:
        try:
            result["summary"] = collect(config, stream=open("/dev/null", "w"))
        except BaseException as exc:  # noqa: BLE001  (reported by the test)
            result["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    url = "http://127.0.0.1:8720"
    end = time.monotonic() + 120
    while True:  # the session builds its env before serving
        try:
            browser.goto(url)
            if browser.eval("document.title") is not None and browser.eval(
                "document.querySelector('#root') !== null"
            ):
                break
        except Exception:  # noqa: BLE001
            pass
        assert time.monotonic() < end and "error" not in result, result.get("error")
        time.sleep(1.0)
    tick_run(browser)  # an idle tab steps nothing: run mode
    text = browser.wait_for(
        "document.body.innerText.includes('Keep episode') &&"
        " document.body.innerText.includes('success held') && document.body.innerText"
    )
    for obj in OBJECTS:
        assert obj in text  # the page lists the scene's objects
    assert "agentview" in text and "wrist" in text
    image = wait_for_drawing(browser, "teleop_scene2_bowl")
    region = canvas_region(image)
    assert colours(region) > 300 and region.std() > 15, "the 3D canvas is blank"
    browser.goto(url)  # a reload mid-episode gets the whole page again, not an empty panel
    text = browser.wait_for(
        "document.body.innerText.includes('Keep episode') &&"
        " document.body.innerText.includes('success held') && document.body.innerText"
    )
    assert all(obj in text for obj in OBJECTS) and "agentview" in text
    image = wait_for_drawing(browser, "teleop_scene2_bowl_reloaded")
    region = canvas_region(image)
    assert colours(region) > 300 and region.std() > 15, "the canvas is blank after a reload"
    time.sleep(1.0)
    browser.click_button("Gripper open / close")
    time.sleep(1.5)
    browser.click_button("Keep episode")
    thread.join(60)
    assert "error" not in result, result.get("error")
    summary = result["summary"]
    assert summary.kept == 1
    (record,) = read_episodes(tmp_path / "web")
    assert record["device"] == "web" and record["outcome"] == "kept"
    actions = Source(tmp_path / "web").episode(0).columns["action"]
    gripper = actions[:, 6]
    assert gripper[0] == -1.0 and gripper[-1] == 1.0  # the click closed the gripper mid-episode


def test_leaderboard_page_loads_with_its_table_and_chart(browser):
    page = REPO / "leaderboard" / "index.html"
    if not page.is_file():
        pytest.skip("leaderboard/index.html is not built (occbench leaderboard build)")
    browser.goto(page.as_uri())
    text = browser.text()
    assert "occbench leaderboard" in text
    for task in ("scene1_bowl", "scene2_bowl", "scene7_mug"):
        assert task in text
    broken = browser.eval(
        "[...document.images].filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src)"
    )
    assert broken == [], f"images that do not load: {broken}"
    image = shot(browser, "leaderboard")
    assert colours(image) > 50 and image.std() > 5  # not a blank page


OUTSIDE = """[...document.querySelectorAll('svg.chart')].flatMap(svg => {
  const r = svg.getBoundingClientRect();
  return [...svg.querySelectorAll('text')].map(t => {
    const b = t.getBoundingClientRect();
    return [t.textContent, b.left - r.left, b.top - r.top, r.right - b.right, r.bottom - b.bottom];
  }).filter(x => Math.min(x[1], x[2], x[3], x[4]) < -0.5);
})"""
"""The texts of the page's charts that the browser draws past their chart's edge, with by
how much (left, top, right, bottom; negative: outside)."""


@pytest.mark.parametrize(
    "board", ["", "looks/occlusion", "experiments/tiny-cpu", "experiments/act-scene2-cpu"]
)
def test_each_boards_chart_draws_its_labels_and_legend_inside_it(browser, board):
    page = REPO / "leaderboard" / board / "index.html"
    browser.goto(page.as_uri())
    texts = browser.eval("[...document.querySelectorAll('svg.chart text')].map(t => t.textContent)")
    assert len(texts) >= 7  # five ticks, a task, a row at least
    assert browser.eval(OUTSIDE) == []
    for name in re.findall(r"<tr><td>([^<]+)</td>", page.read_text()):
        assert html.unescape(name) in texts  # each row's full name, not cut short


@pytest.mark.slow  # about 40 s: a small dataset, then the page in software WebGL
def test_dataset_page_shows_the_videos_and_plays_from_a_click(browser, tmp_path):
    sys.path.insert(0, str(REPO / "tests"))
    from lerobot_tiny import collect_dataset

    from occbench.view.dataset import DatasetViewer

    data = collect_dataset(tmp_path / "data", episodes=1, max_steps=40)
    viewer = serve_in_thread(lambda: DatasetViewer(data, port=8730))
    try:
        browser.goto(viewer.url)
        wait_for_client(viewer.server)
        text = browser.wait_for(
            "document.body.innerText.includes('Recorded videos') && document.body.innerText"
        )
        assert "40 frames" in text and "agentview" in text and "wrist" in text
        loaded = browser.wait_for(
            "[...document.images].filter(i => i.complete && i.naturalWidth > 0).length >= 2"
            " && [...document.images].filter(i => i.complete && i.naturalWidth > 0).length"
        )
        assert loaded >= 2  # both recorded videos' frames are on the page
        image = wait_for_drawing(browser, "dataset_scene2_bowl")
        region = canvas_region(image)
        assert colours(region) > 300 and region.std() > 15, "the 3D canvas is blank"
        browser.click_button("Play / pause")
        end = time.monotonic() + 30
        while viewer.frame < 10 and time.monotonic() < end:
            time.sleep(0.1)
        assert viewer.frame >= 10  # the click started playback from the stored states
    finally:
        viewer.stop()


class CountingWeb(WebDevice):
    """The web device, counting the control steps it let through."""

    reads = 0

    def read(self):
        step = super().read()
        self.reads += 1
        return step


def page_has(browser: Chromium, text: str, timeout_s: float = 60.0) -> str:
    """Wait until the page's text includes ``text``; the page's text."""
    return browser.wait_for(
        f"document.body.innerText.includes({text!r}) && document.body.innerText", timeout_s
    )


LONG = 3000


@pytest.mark.slow  # about 2-3 min: a live session, a 3000-frame save, WebGL in software
def test_teleop_idle_tab_steps_nothing_a_long_episode_is_kept_a_failed_save_says_where(
    browser, tmp_path, monkeypatch
):
    import dataclasses

    from lerobot.datasets.video_utils import StreamingVideoEncoder

    from occbench.collect import session
    from occbench.collect.saving import load_unsaved
    from occbench.collect.session import CollectConfig, collect
    from occbench.dataset.format import episode_video, image_key, open_lerobot
    from occbench.dataset.journal import JOURNAL

    real = session.record_episode

    def long_episode(*args, **kwargs):
        """The episode driven from the page, its frames repeated to LONG (minutes of it)."""
        ep = real(*args, **kwargs)
        if not ep.kept:
            return ep
        idx = np.arange(LONG) % len(ep)
        return dataclasses.replace(
            ep,
            images={c: v[idx] for c, v in ep.images.items()},
            state=ep.state[idx],
            sim_state=ep.sim_state[idx],
            action=ep.action[idx],
            frame_success=ep.frame_success[idx],
            step_ms=ep.step_ms[idx],
        )

    monkeypatch.setattr(session, "record_episode", long_episode)
    out = tmp_path / "long"
    config = CollectConfig(task="scene2_bowl", out=out, device="web", episodes=2, image_size=32)
    device = CountingWeb(WebDevice.Config(port=8740))
    result: dict = {}

    def run() -> None:
        try:
            result["summary"] = collect(config, device=device, stream=open("/dev/null", "w"))
        except BaseException as exc:  # noqa: BLE001  (reported by the test)
            result["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    end = time.monotonic() + 120
    while device.server is None or not device.server.get_clients():
        try:
            browser.goto("http://127.0.0.1:8740")
        except Exception:  # noqa: BLE001  (not serving yet)
            pass
        assert time.monotonic() < end and "error" not in result, result.get("error")
        time.sleep(1.0)
    page_has(browser, "(critical cue)", 120)
    text = page_has(browser, "paused: drag the gizmo")  # the first step waits for the operator
    assert "Critical cue: plate_1 (drawn in magenta)" in text  # the cue named on the page
    assert "plate_1: plate, movable (critical cue)" in text
    before = device.reads
    time.sleep(2.0)  # a connected, idle tab
    assert device.reads == before, "an idle tab added steps to the episode"
    image = wait_for_drawing(browser, "teleop_idle")
    assert highlighted_pixels(canvas_region(image)) > 30, "the critical cue is not highlighted"
    tick_run(browser)
    end = time.monotonic() + 60
    while device.reads < before + 10:
        assert time.monotonic() < end, "ticking Run did not step the episode"
        time.sleep(0.1)
    assert "stepping" in page_has(browser, "stepping")
    browser.click_button("Keep episode")
    seen_saving = False
    end = time.monotonic() + 300
    while True:
        text = browser.text()
        if "saving episode 0" in text and not seen_saving:
            seen_saving = True
            shot(browser, "teleop_saving")
        if f"kept (episode 0, {LONG} frames)" in text:
            break
        assert time.monotonic() < end and "error" not in result, result.get("error")
        time.sleep(0.2)
    assert seen_saving, "the page never said it was saving"
    shot(browser, "teleop_kept")

    def crashed(self, video_key, image):
        raise RuntimeError(f"Encoder thread for {video_key} crashed: test")

    monkeypatch.setattr(StreamingVideoEncoder, "feed_frame", crashed)
    time.sleep(1.0)  # episode 2 runs (Run is still ticked)
    browser.click_button("Keep episode")
    text = page_has(browser, "save FAILED", 120)
    assert "raw/unsaved/episode-" in text and f"{LONG} frames are kept in" in text
    shot(browser, "teleop_save_failed")
    monkeypatch.undo()  # the encoder works again (and the episodes are as driven)
    time.sleep(1.0)
    browser.click_button("Discard episode")
    page_has(browser, "last episode: discarded after")
    shot(browser, "teleop_discarded")
    browser.click_button("Quit session")
    thread.join(60)
    assert "error" not in result, result.get("error")
    summary = result["summary"]
    assert (summary.kept, summary.discarded, summary.total_episodes) == (1, 1, 1)
    (unsaved,) = summary.unsaved
    assert len(load_unsaved(unsaved)) == LONG and not (out / JOURNAL).exists()
    ds = open_lerobot(out)
    assert ds.num_frames == LONG
    assert episode_video(ds, 0, image_key("agentview")).shape == (LONG, 32, 32, 3)
