from importlib import metadata

import numpy as np
import pytest

from occbench.libero import data
from occbench.libero.suite import LiberoSuite, libero_10, libero_spatial

needs_data = pytest.mark.skipif(not data.available(), reason="hf-libero wheel not cached")


def test_the_five_suites_are_registered_as_entry_points():
    eps = {ep.name: ep.value for ep in metadata.entry_points(group="occbench.task_suites")}
    for name in data.SUITES:
        assert eps.get(name) == f"occbench.libero.suite:{name}"


def test_unknown_suite_is_refused():
    with pytest.raises(data.LiberoDataError, match="unknown LIBERO suite 'libero_11'"):
        LiberoSuite("libero_11")


@needs_data
@pytest.mark.parametrize(
    ("suite", "count", "steps"),
    [("libero_spatial", 10, 280), ("libero_object", 10, 280), ("libero_goal", 10, 300),
     ("libero_10", 10, 520), ("libero_90", 90, 400)],
)
def test_each_suite_lists_its_tasks_with_liberos_step_budget(suite, count, steps):
    s = LiberoSuite(suite)
    files = s.task_files()
    assert len(files) == count and list(files) == sorted(files)
    first = next(iter(files))
    assert first.startswith(f"{suite}/") and files[first].name == first.split("/")[1] + ".bddl"
    assert s.max_steps(first) == steps
    assert s.init_state_file(first).name == first.split("/")[1] + ".pruned_init"


@needs_data
def test_raw_init_states_are_liberos_fifty():
    s = libero_spatial()
    tid = "libero_spatial/pick_up_the_black_bowl_next_to_the_plate_and_place_it_on_the_plate"
    states = s.raw_init_states(tid)
    assert states.shape[0] == 50 and states.dtype == np.float64
    assert np.all(states[:, 0] == states[0, 0])  # LIBERO stores them at one sim time


@needs_data
def test_a_task_of_another_suite_is_refused():
    with pytest.raises(data.LiberoDataError, match="is not a task of libero_10"):
        libero_10().max_steps("libero_spatial/anything")
