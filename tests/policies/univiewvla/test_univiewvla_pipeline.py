"""occbench train and the three plug-in policies, on a tiny ring-replayed dataset."""

import json
import os
import socket
from pathlib import Path

import numpy as np
import pytest
import torch

from occbench.collect import CollectConfig, collect
from occbench.policies.registry import PolicyError, build
from occbench.policies.univiewvla.checkpoint import load_checkpoint
from occbench.policies.univiewvla.errors import UniviewVLAError
from occbench.policies.univiewvla.train import TrainConfig, train, weights_digest
from occbench.replay import ReplayConfig, replay

TASK = "scene2_bowl"
RING = ["ring_060", "ring_120", "ring_240", "ring_300", "overhead"]


@pytest.fixture(scope="module")
def ring_data(tmp_path_factory) -> Path:
    """Two 12-step scripted episodes of scene2_bowl, replayed from the LIBERO ring."""
    root = tmp_path_factory.mktemp("uvdata")
    collect(
        CollectConfig(
            task=TASK,
            out=root / "demo",
            device="scripted",
            episodes=2,
            view="none",
            max_steps=12,
            keep_timeouts=True,
        )
    )
    summary = replay(ReplayConfig(root / "demo", root / "ring"), progress=False)
    assert not summary.failed
    return root / "ring"


def _train(policy, data, stage, out, steps, init=None, **kw):
    return train(
        TrainConfig(policy, (data,), stage, out=out, init=init, steps=steps, threads=1, **kw),
        progress=False,
    )


@pytest.fixture(scope="module")
def checkpoints(ring_data, tmp_path_factory) -> dict[str, Path]:
    """A shared tokenizer, then a few world and action steps for each of the three."""
    root = tmp_path_factory.mktemp("uvckpt")
    torch.set_num_threads(1)
    _train("univiewvla", ring_data, "tokenizer", root / "tok", 4)
    out = {}
    for policy in ("two_camera", "three_camera", "univiewvla"):
        _train(policy, ring_data, "world", root / policy, 2, init=root / "tok")
        _train(policy, ring_data, "action", root / policy, 2)
        out[policy] = root / policy
    out["tokenizer"] = root / "tok"
    return out


def test_stages_write_a_loadable_checkpoint_with_its_record(checkpoints, ring_data):
    ck = checkpoints["univiewvla"]
    info = json.loads((ck / "training.json").read_text())
    assert list(info["stages"]) == ["tokenizer", "world", "action"]
    assert info["stages"]["action"]["steps"] == 2 and info["views"] == RING
    assert info["episodes"] == 2 and info["frames"] == 24
    assert (ck / "loss_world.png").stat().st_size > 1000
    loaded = load_checkpoint(ck)
    assert loaded.model.config.view_inputs == "univiewvla"
    assert loaded.model.config.aux_views == tuple(RING)
    three = load_checkpoint(checkpoints["three_camera"]).model.config
    assert three.input_cameras == ("agentview", "wrist", "ring_120")


def test_a_stage_continues_from_the_checkpoint_it_reads(checkpoints, ring_data, tmp_path):
    before = load_checkpoint(checkpoints["two_camera"])
    result = _train("two_camera", ring_data, "action", tmp_path / "more", 1,
                    init=checkpoints["two_camera"])  # fmt: skip
    after = load_checkpoint(tmp_path / "more")
    assert weights_digest(after.model.transformer, after.vq) == result.digest
    # the VQ tokenizer is carried over unchanged, the transformer moved on
    assert weights_digest(after.vq) == weights_digest(before.vq)
    assert weights_digest(after.model.transformer) != weights_digest(before.model.transformer)


def test_stages_refuse_what_they_cannot_start_from(checkpoints, ring_data, tmp_path):
    with pytest.raises(UniviewVLAError, match="is missing; is .* a UniviewVLA checkpoint"):
        _train("univiewvla", ring_data, "world", tmp_path / "fresh", 1)
    with pytest.raises(UniviewVLAError, match="holds a univiewvla model; train --stage world"):
        _train("two_camera", ring_data, "action", tmp_path / "x", 1,
               init=checkpoints["univiewvla"])  # fmt: skip
    demo = ring_data.parent / "demo"
    with pytest.raises(UniviewVLAError, match="no ring cameras: run `occbench replay"):
        _train("univiewvla", demo, "tokenizer", tmp_path / "y", 1)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ddp_rank(rank: int, world: int, port: int, data: str, init: str, out: str) -> None:
    os.environ.update(
        RANK=str(rank), WORLD_SIZE=str(world), LOCAL_RANK=str(rank),
        MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port),
    )  # fmt: skip
    import occbench  # noqa: F401

    result = train(
        TrainConfig("two_camera", (Path(data),), "action", out=Path(out), init=Path(init),
                    steps=3, threads=1, seed=0),
        progress=False,
    )  # fmt: skip
    Path(out, f"digest_{rank}.txt").write_text(result.digest)
    import torch.distributed as dist

    dist.destroy_process_group()


def test_two_gloo_processes_train_one_model(checkpoints, ring_data, tmp_path):
    import torch.multiprocessing as tmp

    out = tmp_path / "ddp"
    out.mkdir()
    port = _free_port()
    tmp.spawn(
        _ddp_rank,
        args=(2, port, str(ring_data), str(checkpoints["two_camera"]), str(out)),
        nprocs=2,
        join=True,
    )
    d0, d1 = ((out / f"digest_{r}.txt").read_text() for r in (0, 1))
    assert d0 == d1  # gradients were averaged: both ranks hold the same weights
    saved = load_checkpoint(out)
    assert weights_digest(saved.model.transformer, saved.vq) == d0
    start = load_checkpoint(checkpoints["two_camera"])
    assert weights_digest(start.model.transformer, start.vq) != d0
    assert json.loads((out / "training.json").read_text())["stages"]["action"]["processes"] == 2


def _obs(rng, cams):
    return {c: rng.integers(0, 255, (128, 128, 3), dtype=np.uint8) for c in cams}


def test_univiewvla_reselects_every_30_steps_by_lowest_entropy(checkpoints):
    from occbench import catalog
    from occbench.protocol import EpisodeContext

    policy, _ = build("univiewvla", {"checkpoint": str(checkpoints["univiewvla"])})
    assert policy.needs.cameras == ("agentview", "wrist") and policy.needs.image_size == 128
    problem = catalog.load(TASK)
    policy.reset(EpisodeContext(TASK, problem))
    rng = np.random.default_rng(0)
    actions = [policy.act(_obs(rng, ("agentview", "wrist"))) for _ in range(61)]
    assert all(a.shape == (7,) and np.all(np.abs(a) <= 1) for a in actions)
    assert {a[6] for a in actions} <= {-1.0, 1.0}  # gripper binarised
    extra = policy.episode_extra()
    assert [v["step"] for v in extra["views"]] == [0, 30, 60]
    for v in extra["views"]:
        assert sorted(v["entropies"]) == sorted(RING)
        assert v["view"] == min(v["entropies"], key=v["entropies"].get)
    assert extra["aux_tokens_per_view"] == 16


def test_fixed_and_full_view_modes(checkpoints):
    from occbench import catalog
    from occbench.protocol import EpisodeContext

    ctx = EpisodeContext(TASK, catalog.load(TASK))
    rng = np.random.default_rng(1)
    fixed, _ = build("univiewvla", {"checkpoint": str(checkpoints["univiewvla"]),
                                    "views": "ring_240"})  # fmt: skip
    fixed.reset(ctx)
    for _ in range(31):
        fixed.act(_obs(rng, ("agentview", "wrist")))
    assert [v["view"] for v in fixed.episode_extra()["views"]] == ["ring_240", "ring_240"]
    full, _ = build("univiewvla", {"checkpoint": str(checkpoints["univiewvla"]), "views": "full"})
    full.reset(ctx)
    full.act(_obs(rng, ("agentview", "wrist")))
    assert full.episode_extra()["aux_tokens_per_view"] == 625
    with pytest.raises(PolicyError, match="views='ring_999': not auto, full or one of"):
        build("univiewvla", {"checkpoint": str(checkpoints["univiewvla"]), "views": "ring_999"})


def test_policies_refuse_a_checkpoint_of_another_kind(checkpoints, tmp_path):
    with pytest.raises(
        PolicyError, match="holds a two_camera model; score it with --policy two_camera"
    ):
        build("univiewvla", {"checkpoint": str(checkpoints["two_camera"])})
    with pytest.raises(PolicyError, match="needs --policy-arg checkpoint=DIR"):
        build("three_camera", {})
    with pytest.raises(PolicyError, match="config.json is missing; is .* a UniviewVLA checkpoint"):
        build("two_camera", {"checkpoint": str(tmp_path)})


def test_scoring_the_three_policies(checkpoints, tmp_path):
    from occbench.eval.runner import read_records
    from occbench.eval.score import score

    for policy in ("two_camera", "three_camera", "univiewvla"):
        out = tmp_path / policy
        score(
            policy=policy,
            policy_args={"checkpoint": str(checkpoints[policy])},
            tasks=[TASK],
            episodes=1,
            workers=1,
            out=out,
            max_steps=35,
            progress=False,
        )
        (record,) = read_records(out)
        assert record.error is None and record.steps == 35
        if policy == "univiewvla":
            assert [v["step"] for v in record.extra["views"]] == [0, 30]
            assert record.extra["aux_tokens_per_view"] == 16
        else:
            assert record.extra == {}


def test_policy_keys_sit_at_the_top_of_the_episode_line():
    from occbench.eval.episode import EpisodeRecord

    rec = EpisodeRecord(
        "t", 0, 0, 0, False, 5, 0.1, {}, extra={"views": [], "aux_tokens_per_view": 16}
    )
    line = rec.as_json()
    assert line["aux_tokens_per_view"] == 16 and "extra" not in line
    assert EpisodeRecord.from_json(line) == rec


def test_a_codes_cache_gives_the_same_training(checkpoints, ring_data, tmp_path, monkeypatch):
    from occbench.policies.univiewvla import train as train_module

    cache = tmp_path / "codes"
    init = checkpoints["two_camera"]
    first = _train("two_camera", ring_data, "action", tmp_path / "r0", 2, init, codes_cache=cache)
    assert len(list(cache.glob("codes-*.safetensors"))) == 1

    def no_decoding(*args, **kwargs):
        raise AssertionError("a cached stage decoded the videos again")

    monkeypatch.setattr(train_module, "load_episodes", no_decoding)
    again = _train("two_camera", ring_data, "action", tmp_path / "r1", 2, init, codes_cache=cache)
    monkeypatch.undo()
    runs = [first, again]
    plain = _train("two_camera", ring_data, "action", tmp_path / "plain", 2,
                   init=checkpoints["two_camera"])  # fmt: skip
    assert runs[0].digest == runs[1].digest == plain.digest
