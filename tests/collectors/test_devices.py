"""Every collect device through its fake input: keys on a pipe, recorded HID streams, a page."""

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from occbench.collect import registry
from occbench.collect.errors import DeviceNotFound
from occbench.collectors.base import DeviceError, DeviceInput, deadzone
from occbench.collectors.fake_hid import FakeHID
from occbench.collectors.keyboard import KEY_MAP, Keyboard, parse_keys
from occbench.collectors.spacemouse import UDEV_RULE, SpaceMouse
from occbench.collectors.web import WebDevice, pose_delta
from occbench.protocol import EpisodeContext

HID = Path(__file__).parents[1] / "data" / "hid"
OPEN, CLOSED = -1.0, 1.0


@dataclass
class StubView:
    """The two SceneView properties a device reads."""

    eef_pos: np.ndarray
    eef_rot: np.ndarray


def context(view=None) -> EpisodeContext:
    view = view or StubView(np.array([0.0, 0.0, 1.0]), np.eye(3))
    return EpisodeContext("stub", None, view)  # type: ignore[arg-type]


# -- registry --------------------------------------------------------------------


def test_devices_are_found_by_name():
    assert set(registry.entry_points()) >= {"spacemouse", "keyboard", "web", "scripted"}
    assert registry.find("keyboard") is Keyboard
    assert registry.find("occbench.collectors.spacemouse:SpaceMouse") is SpaceMouse
    with pytest.raises(DeviceNotFound, match="unknown device 'joystick'; installed: keyboard"):
        registry.find("joystick")


def test_device_options_are_typed_and_checked():
    mouse = registry.build("spacemouse", {"product_id": "0xc635", "deadzone": "0.2"})
    assert mouse.config.product_id == 50741 and mouse.config.deadzone == 0.2
    with pytest.raises(DeviceNotFound, match="unknown device option 'speed' for device 'web'"):
        registry.build("web", {"speed": "2"})
    with pytest.raises(DeviceNotFound, match="'port' of 'web' must be int, got 'x'"):
        registry.build("web", {"port": "x"})
    with pytest.raises(DeviceNotFound, match="KEY=VALUE"):
        registry.parse_options(["port"])


def test_device_input_is_checked():
    with pytest.raises(ValueError, match=r"shape \(7,\)"):
        DeviceInput(np.zeros(6))
    with pytest.raises(ValueError, match="unknown device events"):
        DeviceInput(np.zeros(7), frozenset({"save"}))
    assert np.allclose(deadzone(np.array([0.05, 0.55, -1.0]), 0.1), [0.0, 0.5, -1.0])


# -- keyboard --------------------------------------------------------------------


@pytest.fixture
def keys():
    read_fd, write_fd = os.pipe()
    kb = Keyboard(Keyboard.Config(speed=0.5, hold_steps=2), stream=read_fd)
    kb.open()
    kb.reset(context())
    yield kb, lambda data: os.write(write_fd, data)
    kb.close()
    os.close(read_fd)
    try:
        os.close(write_fd)
    except OSError:
        pass


def test_keyboard_parses_terminal_input():
    assert parse_keys("w\x1b[A\x1b[D \n\x7fX\x12q") == [
        "w",
        "up",
        "left",
        "space",
        "enter",
        "backspace",
        "x",
        "ctrl-r",
        "q",
    ]


def test_keyboard_moves_while_a_key_is_held(keys):
    kb, press = keys
    assert np.array_equal(kb.read().action, [0, 0, 0, 0, 0, 0, OPEN])
    press(b"r")  # up
    first = kb.read()
    assert np.array_equal(first.action, [0, 0, 0.5, 0, 0, 0, OPEN])
    assert first.raw["keys"] == ["r"]
    assert kb.read().action[2] == 0.5  # held for hold_steps=2
    assert kb.read().action[2] == 0.0
    press(b"wd\x1b[A")  # three presses in one step: three actions, one per step, in order
    assert np.array_equal(kb.read().action, [-0.5, 0, 0, 0, 0, 0, OPEN])  # away (-x)
    assert np.array_equal(kb.read().action, [0, 0.5, 0, 0, 0, 0, OPEN])  # right (+y)
    second = kb.read()
    assert np.array_equal(second.action, [0, 0, 0, 0, 0.5, 0, OPEN])  # pitch up
    assert second.raw["keys"] == ["up"]


def test_keyboard_two_gripper_presses_in_one_step_toggle_twice(keys):
    kb, press = keys
    press(b"  ")
    assert kb.read().action[6] == CLOSED
    assert kb.read().action[6] == OPEN


def test_keyboard_backlog_drops_old_motion_but_keeps_events(keys):
    kb, press = keys
    press(b"wwwwwwww\n")  # key repeat faster than 20 Hz, then keep
    reads = [kb.read() for _ in range(5)]
    assert [r.raw["keys"] for r in reads[:4]] == [["w"], ["w"], ["w"], ["enter"]]
    assert reads[3].events == {"keep"}
    assert reads[4].raw["keys"] == []


def test_keyboard_gripper_and_events(keys):
    kb, press = keys
    press(b" ")
    assert kb.read().action[6] == CLOSED
    press(b"\n")
    assert kb.read().events == {"keep"}
    press(b"\x7f")
    assert kb.read().events == {"discard"}
    press(b"x")
    assert kb.read().events == {"reset"}
    press(b"q")
    assert kb.read().events == {"quit"}
    kb.reset(context())
    assert kb.read().action[6] == OPEN


def test_keyboard_prints_its_key_map_and_reports_a_closed_terminal():
    read_fd, write_fd = os.pipe()
    kb = Keyboard(stream=read_fd)
    kb.open()
    assert kb.usage() == KEY_MAP and "space" in KEY_MAP and "backspace" in KEY_MAP
    os.close(write_fd)
    with pytest.raises(DeviceError, match="input closed.*--resume"):
        kb.read()
    kb.close()
    os.close(read_fd)


# -- spacemouse ------------------------------------------------------------------


def mouse_from(name: str, **options) -> SpaceMouse:
    mouse = SpaceMouse(backend=FakeHID.from_file(HID / name, **options))
    mouse.open()
    mouse.reset(context())
    return mouse


def test_spacemouse_compact_two_report_stream():
    mouse = mouse_from("compact.jsonl")
    assert mouse.product_id == 0xC635 and "SpaceMouse Compact" in mouse.usage()
    steps = [mouse.read() for _ in range(8)]
    actions = np.array([s.action for s in steps])
    # report 1 (towards the operator) -> +x; report 2 (twist) -> yaw; the axes persist
    assert np.allclose(actions[0], [1, 0, 0, 0, 0, 0, OPEN])
    assert np.allclose(actions[1], [1, 0, 0, 0, 0, 1, OPEN])
    assert actions[2, 6] == CLOSED  # left button: gripper
    assert actions[3, 6] == CLOSED
    # x inside the deadzone, z pressed down past full scale: clipped, down
    assert np.allclose(actions[4], [0, 0, -1, 0, 0, 0, CLOSED])
    assert [set(s.events) for s in steps] == [
        set(),
        set(),
        set(),
        set(),
        set(),
        {"reset"},
        {"discard"},
        set(),
    ]
    assert np.allclose(actions[7], [0, 0, 0, 0, 0, 0, CLOSED])
    assert steps[4].raw["reports"] == 2
    assert mouse.read().raw["reports"] == 0  # the stream is over: idle
    mouse.close()


def test_spacemouse_six_axis_report_and_quick_taps():
    mouse = mouse_from("wireless.jsonl")
    a = [mouse.read().action for _ in range(4)]
    assert np.allclose(a[0], [0, -1, 0, 0, (0.5 - 0.1) / 0.9, 0, OPEN])
    assert np.allclose(a[1], [-1, 0, 0, 0, 0, 0, OPEN])  # the later report of the step wins
    assert a[2][6] == CLOSED
    assert a[3][6] == OPEN  # released and pressed again within one step: still a press
    mouse.close()


def test_spacemouse_unplugged_is_a_device_error():
    mouse = mouse_from("unplug.jsonl", on_end="unplug")
    mouse.read(), mouse.read()
    with pytest.raises(DeviceError, match="unplugged.*--resume"):
        mouse.read()


def test_spacemouse_open_failures_say_what_to_do(tmp_path):
    with pytest.raises(DeviceError, match="no 3Dconnexion SpaceMouse found") as missing:
        SpaceMouse(backend=FakeHID(present=False), proc=tmp_path).open()
    assert UDEV_RULE in str(missing.value) and "udevadm control --reload-rules" in str(
        missing.value
    )
    (tmp_path / "4242").mkdir()
    (tmp_path / "4242" / "comm").write_text("spacenavd\n")
    denied = FakeHID(product_id=0xC635, open_error="open failed")
    with pytest.raises(DeviceError) as held:
        SpaceMouse(backend=denied, proc=tmp_path).open()
    message = str(held.value)
    assert "cannot open SpaceMouse Compact" in message
    assert "spacenavd (pid 4242)" in message and "sudo systemctl stop spacenavd" in message
    assert UDEV_RULE in message and "\n" not in message
    with pytest.raises(DeviceError, match="no SpaceMouse Compact found"):
        SpaceMouse(SpaceMouse.Config(product_id=0xC635), backend=FakeHID()).open()


def test_spacemouse_replays_a_stream_through_its_options():
    mouse = registry.build("spacemouse", {"replay": str(HID / "compact.jsonl")})
    mouse.open()
    mouse.reset(context())
    steps = [mouse.read() for _ in range(8)]
    assert steps[0].action[0] == 1.0
    assert [("quit" in s.events) for s in steps] == [False] * 7 + [True]  # the stream ended
    mouse.close()


# -- web ---------------------------------------------------------------------------


@pytest.fixture
def page():
    # no tab here, and no operator: every read steps
    web = WebDevice(WebDevice.Config(port=8765, wait_for_client=False, wait_for_input=False))
    web.open()
    yield web
    web.close()


def test_web_gizmo_sets_the_step(page):
    view = StubView(np.array([0.1, 0.0, 1.0]), np.eye(3))
    page.reset(context(view))
    assert page.url.startswith("http://127.0.0.1:")
    assert np.allclose(page.read().action, [0, 0, 0, 0, 0, 0, OPEN], atol=1e-9)
    half_turn_z = np.array([np.cos(0.125), 0.0, 0.0, np.sin(0.125)])  # 0.25 rad about z
    page.set_target(view.eef_pos + [0.02, -0.10, 0.0], half_turn_z)
    action = page.read().action
    assert np.allclose(action, [0.4, -1.0, 0, 0, 0, 0.5, OPEN], atol=1e-6)


def test_web_buttons_through_their_callbacks(page):
    page.reset(context())
    for name, expected in (
        ("keep", {"keep"}),
        ("discard", {"discard"}),
        ("reset", {"reset"}),
        ("quit", {"quit"}),
    ):
        for callback in page.buttons[name]._impl.update_cb:  # what a click in the page runs
            callback(None)
        assert page.read().events == expected
    for callback in page.buttons["gripper"]._impl.update_cb:
        callback(None)
    step = page.read()
    assert step.action[6] == CLOSED and step.events == frozenset()


def test_pose_delta_is_the_world_frame_rotation():
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about z
    wxyz = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    dpos, drot = pose_delta(np.ones(3), wxyz, np.zeros(3), rot)
    assert np.allclose(dpos, 1.0) and np.allclose(drot, 0.0, atol=1e-9)
    dpos, drot = pose_delta(np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3), rot)
    assert np.allclose(drot, [0, 0, -np.pi / 2])


def test_keyboard_puts_a_terminal_in_cbreak_mode_and_back():
    import pty
    import termios

    controller, terminal = pty.openpty()
    before = termios.tcgetattr(terminal)
    kb = Keyboard(stream=terminal)
    kb.open()
    during = termios.tcgetattr(terminal)
    assert not during[3] & termios.ICANON and not during[3] & termios.ECHO
    assert during[3] & termios.ISIG  # Ctrl-C still interrupts
    os.write(controller, b"a")
    kb.reset(context())
    assert kb.read().action[1] == -0.5
    kb.close()
    assert termios.tcgetattr(terminal) == before
    os.close(controller)
    os.close(terminal)
