"""The validated versions are pinned once and the installed ones are recorded."""

from occbench import versions


def test_pins_are_the_validated_set():
    pins = versions.pinned()
    assert pins["robosuite"] == "==1.5.1"
    assert pins["mujoco"] == "==3.9.0"
    assert pins["lerobot"] == "==0.6.1"
    assert pins["opencv-python"] == pins["opencv-python-headless"]


def test_installed_versions_satisfy_the_pins():
    found = versions.installed()
    assert found["robosuite"] == "1.5.1" and found["mujoco"] == "3.9.0"
    assert found["numpy"].startswith("2.2.")


def test_manifest_records_backend_and_versions():
    m = versions.manifest()
    assert m["gl_backend"] in ("egl", "osmesa") and m["versions"]["mujoco"] == "3.9.0"
    assert m["occbench"] == "0.1.0"
