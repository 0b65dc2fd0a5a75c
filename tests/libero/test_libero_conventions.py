"""LeRobot's LIBERO conventions: names, orientation, and a LIBERO-layout ACT scored unchanged."""

import numpy as np
import pytest

from occbench.dataset import conventions
from occbench.dataset.conventions import LIBERO, OCCBENCH, ConventionsError


def _upright(h=4, w=5):
    return np.arange(h * w * 3, dtype=np.uint8).reshape(h, w, 3)


def test_libero_images_are_robosuites_frame_rotated_180_degrees():
    up = _upright()
    raw = up[::-1]  # robosuite's frame: OpenGL rows, bottom-up
    rotated = raw[::-1, ::-1]  # LiberoProcessorStep: flip H and W
    assert np.array_equal(LIBERO.present(up), rotated)
    assert np.array_equal(LIBERO.restore(LIBERO.present(up)), up)
    assert np.array_equal(OCCBENCH.present(up), up)


def test_keys_map_to_occbench_cameras():
    assert LIBERO.camera_of("observation.images.image") == "agentview"
    assert LIBERO.camera_of("observation.images.image2") == "wrist"
    assert LIBERO.camera_of("observation.images.agentview") is None
    assert LIBERO.camera_of("observation.state") is None
    assert OCCBENCH.camera_of("observation.images.ring_90") == "ring_90"
    assert LIBERO.image_key("wrist") == "observation.images.image2"
    with pytest.raises(ConventionsError, match="no key for camera 'ring_90'"):
        LIBERO.image_key("ring_90")


def test_frame_renames_and_orients_an_observation():
    up = _upright()
    state = np.arange(8.0)
    frame = LIBERO.frame({"agentview": up, "wrist": up + 1, "state": state})
    assert sorted(frame) == [
        "observation.images.image", "observation.images.image2", "observation.state"
    ]
    assert np.array_equal(frame["observation.images.image2"], (up + 1)[:, ::-1])
    assert frame["observation.state"] is state


def test_registered_by_name_and_detected_from_keys():
    assert set(conventions.names()) >= {"occbench", "libero"}
    assert conventions.get("libero") is LIBERO
    with pytest.raises(ConventionsError, match="unknown conventions 'lerobot'"):
        conventions.get("lerobot")
    cams = {"agentview", "wrist"}.__contains__
    libero_keys = ["observation.images.image", "observation.images.image2", "observation.state"]
    assert conventions.detect(libero_keys, cams) is LIBERO
    assert conventions.detect(["observation.images.wrist"], cams) is OCCBENCH
    assert conventions.detect(["observation.state"], cams) is OCCBENCH


def test_a_registration_that_does_not_load_names_it_and_the_fix(monkeypatch):
    from importlib import metadata

    stale = metadata.EntryPoint("libero", "occbench.libero.conventions:LIBERO", conventions.GROUP)
    monkeypatch.setattr(conventions.metadata, "entry_points", lambda group: [stale])
    with pytest.raises(ConventionsError, match=r"'libero' \(occbench.libero.conventions:LIBERO\) "
                       r"does not load \(No module named 'occbench.libero.conventions'\); "
                       r"reinstall"):  # fmt: skip
        conventions.get("libero")
