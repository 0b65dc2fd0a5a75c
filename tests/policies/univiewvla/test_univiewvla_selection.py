import math

import pytest
import torch

from occbench.policies.univiewvla.errors import AuxViewError
from occbench.policies.univiewvla.selection import (
    SelectionConfig,
    ViewSelector,
    mean_entropy,
    select_view,
)

VIEWS = ("ring_060", "ring_120", "overhead")


def test_mean_entropy_values():
    uniform4 = torch.full((3, 4), 0.25)
    assert mean_entropy(uniform4) == pytest.approx(math.log(4))
    onehot = torch.zeros(2, 5)
    onehot[:, 1] = 1.0
    assert mean_entropy(onehot) == 0.0
    mixed = torch.stack([torch.full((4,), 0.25), torch.tensor([1.0, 0, 0, 0])])
    assert mean_entropy(mixed) == pytest.approx(math.log(4) / 2)


def test_selects_lowest_mean_entropy_on_constructed_distributions():
    peaked = torch.tensor([[0.97, 0.01, 0.01, 0.01]] * 3)
    flat = torch.full((3, 4), 0.25)
    half = torch.tensor([[0.5, 0.5, 0.0, 0.0]] * 3)
    entropies = {"ring_060": mean_entropy(flat), "ring_120": mean_entropy(peaked),
                 "overhead": mean_entropy(half)}  # fmt: skip
    assert select_view(entropies) == "ring_120"
    assert select_view({"ring_060": 0.5, "overhead": 0.5}) == "ring_060"  # tie: first listed


def test_reselects_every_30_steps_and_records_rounds():
    sel = ViewSelector(SelectionConfig(views=VIEWS))
    log = []
    for step in range(0, 100, 10):  # a 10-step chunk per query
        views = sel.candidates(step)
        log.append(len(views))
        if len(views) > 1:
            best = VIEWS[(step // 30) % 3]
            sel.update(step, {v: (0.1 if v == best else 1.0) for v in views})
    assert log == [3, 1, 1, 3, 1, 1, 3, 1, 1, 3]
    assert [r["step"] for r in sel.history] == [0, 30, 60, 90]
    assert [r["view"] for r in sel.history] == ["ring_060", "ring_120", "overhead", "ring_060"]
    assert sel.history[1]["entropies"] == {"ring_060": 1.0, "ring_120": 0.1, "overhead": 1.0}
    assert sel.current == "ring_060"
    sel.reset()
    assert sel.history == [] and sel.due(0)


def test_fixed_mode_always_uses_the_manual_view():
    sel = ViewSelector(SelectionConfig(views=VIEWS, mode="fixed", fixed_view="overhead"))
    assert sel.candidates(0) == ("overhead",)
    assert sel.update(0, {"overhead": 2.0}) == "overhead"
    assert sel.candidates(45) == ("overhead",)
    assert sel.history == [{"step": 0, "view": "overhead", "entropies": {"overhead": 2.0}}]


def test_bad_configs_raise():
    with pytest.raises(AuxViewError, match="fixed_view"):
        SelectionConfig(views=VIEWS, mode="fixed", fixed_view="ring_999")
    with pytest.raises(AuxViewError, match="mode"):
        SelectionConfig(views=VIEWS, mode="best")
    with pytest.raises(AuxViewError, match="not candidates"):
        ViewSelector(SelectionConfig(views=VIEWS)).update(0, {"agentview": 0.1})
    with pytest.raises(AuxViewError, match="no view selected"):
        _ = ViewSelector(SelectionConfig(views=VIEWS)).current
