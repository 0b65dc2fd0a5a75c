"""Import occbench before anything imports mujoco: it picks the headless GL backend."""

import os

import pytest

import occbench  # noqa: F401

# -- CI: a test that cannot run is a failure, not a skip ----------------------------------
# .ci/run sets OCCBENCH_CI=1 after installing every extra (ray, libero, calvin, chromium,
# the calvin_env checkout): there, a skip means a missing piece, and it fails the run with
# its reason instead of passing silently.

CI = os.environ.get("OCCBENCH_CI") == "1"


def _fail_skip(report) -> None:
    if CI and report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else report.longrepr
        report.outcome = "failed"
        report.longrepr = f"skipped under OCCBENCH_CI=1, which fails: {reason}"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Under OCCBENCH_CI=1 a skipped test (skip, skipif, importorskip) fails."""
    outcome = yield
    _fail_skip(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    """Under OCCBENCH_CI=1 a module skipped at import (importorskip, allow_module_level) fails."""
    outcome = yield
    _fail_skip(outcome.get_result())


@pytest.fixture()
def scratch_suite(tmp_path, monkeypatch):
    """A copy of the shipped occlusion folder (no init states) that the catalog reads instead."""
    import shutil

    from occbench import catalog

    real = catalog.task_root() / "occlusion"
    root = tmp_path / "tasks"
    shutil.copytree(real, root / "occlusion", ignore=shutil.ignore_patterns("*.npz"))
    monkeypatch.setattr(catalog, "task_root", lambda: root)
    catalog.suite.cache_clear()
    yield root / "occlusion"
    catalog.suite.cache_clear()


# -- xdist: a file's tests on one worker -----------------------------------------------------
# .ci/run and `make test` run the suites with `-n 2 --dist loadgroup`. Each file's tests go
# to one worker (its module fixtures are built once), and CALVIN's folder to one worker (its
# session fixtures, made by CALVIN's own env, are built once).


def pytest_collection_modifyitems(config, items):
    """Mark each test with its xdist group: its file, or ``tests/calvin`` for CALVIN's."""
    for item in items:
        path = item.nodeid.split("::")[0]
        group = "tests/calvin" if path.startswith("tests/calvin/") else path
        item.add_marker(pytest.mark.xdist_group(group))
