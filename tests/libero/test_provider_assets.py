from pathlib import Path

import pytest

from occbench.errors import OccbenchError
from occbench.libero import assets


@pytest.fixture(autouse=True)
def _fresh(monkeypatch):
    assets._resolve.cache_clear()
    yield
    assets._resolve.cache_clear()


def _fake_tree(root: Path) -> Path:
    for marker in assets.MARKERS:
        (root / marker).mkdir(parents=True)
    return root


def test_env_variable_wins_over_wheels(tmp_path, monkeypatch):
    tree = _fake_tree(tmp_path / "my_libero_assets")
    monkeypatch.setenv(assets.ENV_VAR, str(tree))
    assert assets.assets_root() == tree.resolve()


def test_env_variable_naming_a_non_assets_folder_is_one_line(tmp_path, monkeypatch):
    (tmp_path / "scenes").mkdir()
    monkeypatch.setenv(assets.ENV_VAR, str(tmp_path))
    with pytest.raises(OccbenchError) as err:
        assets.assets_root()
    message = str(err.value)
    assert "\n" not in message and assets.ENV_VAR in message and "articulated_objects/" in message
    assert isinstance(err.value, FileNotFoundError)


def test_missing_wheels_name_the_extra(monkeypatch):
    monkeypatch.delenv(assets.ENV_VAR, raising=False)
    monkeypatch.setattr(assets, "_wheel_root", lambda: None)
    with pytest.raises(assets.LiberoAssetsError, match=r"\.\[libero\]"):
        assets.assets_root()
    assert not assets.available()


@pytest.mark.skipif(assets._wheel_root() is None, reason="the libero extra is not installed")
def test_wheels_tree_holds_libero_scenes(monkeypatch):
    monkeypatch.delenv(assets.ENV_VAR, raising=False)
    root = assets.assets_root()
    assert root.name == "assets" and root.parent.name == assets.WHEEL_PACKAGE
    assert (root / "scenes" / "libero_kitchen_tabletop_base_style.xml").is_file()
    assert (root / "articulated_objects" / "wooden_cabinet.xml").is_file()
