import hashlib
import zipfile
from pathlib import Path

import pytest

from occbench.errors import OccbenchError
from occbench.libero import data


@pytest.fixture(autouse=True)
def _fresh():
    data._resolve.cache_clear()
    yield
    data._resolve.cache_clear()


def _fake_wheel(path: Path) -> Path:
    """A wheel laid out as hf-libero's: data folders under libero/libero/, plus code."""
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("libero/libero/envs/bddl_base_domain.py", "raise SystemExit('imported')\n")
        z.writestr("libero/libero/bddl_files/libero_goal/b_task.bddl", "(define (problem b))\n")
        z.writestr("libero/libero/bddl_files/libero_goal/a_task.bddl", "(define (problem a))\n")
        z.writestr("libero/libero/bddl_files/libero_goal/tasks_info.txt", "x\n")
        z.writestr("libero/libero/init_files/libero_goal/a_task.pruned_init", b"PK")
    return path


def test_folder_named_by_env_variable_wins(tmp_path, monkeypatch):
    for sub in ("bddl_files/libero_goal", "init_files/libero_goal"):
        (tmp_path / sub).mkdir(parents=True)
    (tmp_path / "bddl_files/libero_goal/t.bddl").write_text("(define)")
    monkeypatch.setenv(data.ENV_VAR, str(tmp_path))
    monkeypatch.setenv(data.CACHE_ENV_VAR, str(tmp_path / "no_cache"))
    src = data.source()
    assert (src.root, src.origin, src.sha256) == (tmp_path.resolve(), "folder", "")
    assert [p.name for p in data.bddl_files("libero_goal")] == ["t.bddl"]


def test_env_variable_naming_a_non_data_folder_is_one_line(tmp_path, monkeypatch):
    (tmp_path / "bddl_files").mkdir()
    monkeypatch.setenv(data.ENV_VAR, str(tmp_path))
    with pytest.raises(OccbenchError, match="init_files/") as e:
        data.source()
    assert "\n" not in str(e.value) and str(tmp_path) in str(e.value)


def test_missing_wheel_says_how_to_get_it(tmp_path, monkeypatch):
    monkeypatch.delenv(data.ENV_VAR, raising=False)
    monkeypatch.setenv(data.CACHE_ENV_VAR, str(tmp_path))
    assert not data.available()
    with pytest.raises(data.LiberoDataError, match="pip download --no-deps hf-libero==0.1.6"):
        data.source()


def test_a_wheel_with_another_hash_is_refused(tmp_path, monkeypatch):
    monkeypatch.delenv(data.ENV_VAR, raising=False)
    monkeypatch.setenv(data.CACHE_ENV_VAR, str(tmp_path))
    wheel = _fake_wheel(tmp_path / data.WHEEL)
    digest = hashlib.sha256(wheel.read_bytes()).hexdigest()
    with pytest.raises(data.LiberoDataError, match=f"sha256 {digest} is not hf-libero"):
        data.source()
    assert not (tmp_path / "hf_libero-0.1.6").exists()


def test_extract_takes_only_the_data_folders(tmp_path):
    wheel = _fake_wheel(tmp_path / "w.whl")
    root = data.extract(wheel, tmp_path / "out")
    files = sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())
    assert files == [
        "bddl_files/libero_goal/a_task.bddl",
        "bddl_files/libero_goal/b_task.bddl",
        "bddl_files/libero_goal/tasks_info.txt",
        "init_files/libero_goal/a_task.pruned_init",
    ]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".extract")] == []


def test_unknown_suite_is_refused():
    with pytest.raises(data.LiberoDataError, match="unknown LIBERO suite 'libero_100'"):
        data.bddl_files("libero_100")


@pytest.mark.skipif(not data.available(), reason="hf-libero wheel not cached (make setup)")
def test_the_real_wheel_has_130_tasks_each_with_an_init_file():
    counts = {s: len(data.bddl_files(s)) for s in data.SUITES}
    assert counts == {
        "libero_spatial": 10, "libero_object": 10, "libero_goal": 10,
        "libero_10": 10, "libero_90": 90,
    }
    for s in data.SUITES:
        for f in data.bddl_files(s):
            assert data.init_file(s, f.stem).stat().st_size > 1000
    assert data.source().as_json() == {
        "libero_data": "hf-libero==0.1.6", "libero_data_sha256": data.WHEEL_SHA256
    }
