"""occbench train and the three plug-in policies, on a tiny ring-replayed dataset."""

import json
import os
import socket
from dataclasses import replace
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
    assert info["interval"] == 10 and load_checkpoint(ck).model.config.interval == 10
    action = info["stages"]["action"]
    assert action["global_batch"] == 4 and action["batch_per_process"] == 4
    assert action["fast_clipped"]["chunks"] == 2 * 4  # every sampled chunk counted
    assert 0.0 <= info["stages"]["tokenizer"]["fast_fit_clipped"] < 0.05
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
                    steps=3, threads=1, seed=0, batch_size=4),
        progress=False,
    )  # fmt: skip
    Path(out, f"digest_{rank}.txt").write_text(result.digest)
    import torch.distributed as dist

    dist.destroy_process_group()


@pytest.mark.slow  # about 20-25 s: two spawned processes under torch.distributed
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
    stage = json.loads((out / "training.json").read_text())["stages"]["action"]
    assert stage["global_batch"] == 4 and stage["batch_per_process"] == 2  # split, not doubled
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


def test_the_fixed_view_mode(checkpoints):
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
    assert fixed.episode_extra()["aux_tokens_per_view"] == 16
    with pytest.raises(PolicyError, match="views='ring_999': not auto, manual, oracle, oracle:"):
        build("univiewvla", {"checkpoint": str(checkpoints["univiewvla"]), "views": "ring_999"})


@pytest.mark.parametrize(
    ("args", "first"),
    [({"views": "full"}, "views=full: "),
     ({"views": "oracle", "oracle_tokens": "full"}, "oracle_tokens=full: ")],
)  # fmt: skip
def test_actions_after_a_full_view_are_refused_they_are_never_trained(args, first, tmp_path):
    # refused with the config, before any checkpoint is read (there is none here)
    with pytest.raises(PolicyError) as err:
        build("univiewvla", {"checkpoint": str(tmp_path / "none"), **args})
    message = str(err.value)
    assert message.startswith(first) and "\n" not in message
    assert "never after a full 625-token view" in message


def test_a_full_view_is_refused_by_score_in_one_line(tmp_path, capsys):
    from occbench.cli import main

    out = tmp_path / "run"
    argv = ["score", "--policy", "univiewvla", "--policy-arg", f"checkpoint={tmp_path}",
            "--policy-arg", "views=full", "--tasks", TASK, "--episodes", "1",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "views=full: the action stage trains" in err
    assert not out.exists()


def test_policies_refuse_a_checkpoint_of_another_kind(checkpoints, tmp_path):
    with pytest.raises(
        PolicyError, match="holds a two_camera model; score it with --policy two_camera"
    ):
        build("univiewvla", {"checkpoint": str(checkpoints["two_camera"])})
    with pytest.raises(PolicyError, match="needs --policy-arg checkpoint=DIR"):
        build("three_camera", {})
    with pytest.raises(PolicyError, match="config.json is missing; is .* a UniviewVLA checkpoint"):
        build("two_camera", {"checkpoint": str(tmp_path)})


@pytest.mark.parametrize(
    "policy",
    [
        "univiewvla",
        # about 9 s each; the UniviewVLA case scores the same model path with views on top
        pytest.param("two_camera", marks=pytest.mark.slow),
        pytest.param("three_camera", marks=pytest.mark.slow),
    ],
)
def test_scoring_the_three_policies(policy, checkpoints, tmp_path):
    from occbench.eval.runner import read_records
    from occbench.eval.score import score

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
        assert set(record.extra) == {"fast_clipped"} and record.extra["fast_clipped"] >= 0


def test_policy_keys_sit_at_the_top_of_the_episode_line():
    from occbench.eval.episode import EpisodeRecord

    rec = EpisodeRecord(
        "t", 0, 0, 0, False, 5, 0.1, {}, extra={"views": [], "aux_tokens_per_view": 16}
    )
    line = rec.as_json()
    assert line["aux_tokens_per_view"] == 16 and "extra" not in line
    assert EpisodeRecord.from_json(line) == rec


@pytest.mark.slow  # about 15 s: a training stage run twice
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


@pytest.mark.slow  # about 10 s: five training steps (cosine_lr: test_univiewvla_config)
def test_the_learning_rate_follows_the_cosine_it_records(checkpoints, ring_data, tmp_path):
    result = _train("two_camera", ring_data, "action", tmp_path / "lr", 5,
                    init=checkpoints["two_camera"], lr=1e-3, lr_min=1e-4)  # fmt: skip
    np.testing.assert_allclose(result.lrs, [1e-3, 8.681980515e-4, 5.5e-4, 2.318019485e-4, 1e-4])
    lr = json.loads((tmp_path / "lr" / "training.json").read_text())["stages"]["action"]["lr"]
    assert lr == pytest.approx({"first": 1e-3, "middle": 5.5e-4, "last": 1e-4})


def test_the_interval_is_fixed_when_the_model_is_made(checkpoints, ring_data, tmp_path):
    with pytest.raises(UniviewVLAError, match=r"predicts t -> t\+10, not --interval 4"):
        _train("univiewvla", ring_data, "action", tmp_path / "x", 1,
               init=checkpoints["univiewvla"], interval=4)  # fmt: skip
    # a new model made from the tokenizer's checkpoint takes the interval given
    _train("two_camera", ring_data, "world", tmp_path / "k4", 1,
           init=checkpoints["univiewvla"], interval=4)  # fmt: skip
    assert load_checkpoint(tmp_path / "k4").model.config.interval == 4


def test_examples_look_interval_steps_ahead_and_count_clips(checkpoints):
    from types import SimpleNamespace

    from occbench.policies.univiewvla.compression import compress
    from occbench.policies.univiewvla.data import Episode
    from occbench.policies.univiewvla.train import ClipCount, action_examples, world_examples

    model = load_checkpoint(checkpoints["univiewvla"]).model
    cfg = replace(model.config, interval=3, aux_views=("ring_120",))
    fake = SimpleNamespace(config=cfg, fast=model.fast)
    n = 8
    # frame t of every camera has all codes equal to t: a target names its frame
    codes = {c: torch.arange(n)[:, None].repeat(1, 625) for c in ("agentview", "wrist", "ring_120")}
    low, high = model.fast.bounds
    actions = np.tile((low + high) / 2, (n, 1)).astype(np.float32)
    actions[5, 0] = high[0] + 1.0  # one value beyond the 99th quantile
    ep = Episode("put the bowl", actions, {}, codes)
    rng = np.random.default_rng(0)
    for ex in world_examples([ep], fake, 40, rng):
        t = int(ex.context.frames["agentview"][1, 0])
        assert int(ex.target[0]) == min(t + 3, n - 1)
    embedding = torch.randn(n, 8)
    clips = ClipCount()
    examples = action_examples([ep], fake, embedding, 30, rng, clips)
    for ex in examples:
        t = int(ex.context.frames["agentview"][1, 0])
        want = compress(codes["ring_120"][t], codes["ring_120"][min(t + 3, n - 1)], embedding, 16)
        assert torch.equal(ex.compact.codes, want.codes)
    # the chunk from t covers action 5 when t <= 5 < t + 10: every start but 6 and 7
    starts = [int(ex.context.frames["agentview"][1, 0]) for ex in examples]
    assert clips.chunks == 30 and clips.clipped_values == sum(t <= 5 for t in starts)
    assert clips.clipped_chunks == clips.clipped_values


def test_frames_render_are_the_recorded_images(ring_data):
    from occbench.dataset import sidecar
    from occbench.dataset.sidecar import image_sha256
    from occbench.policies.univiewvla.data import load_episodes

    cams = ["agentview", "ring_120"]
    rendered = load_episodes([ring_data], cams, progress=False, frames="render")
    decoded = load_episodes([ring_data], cams, progress=False, frames="video")
    records = sidecar.read_episodes(ring_data)
    for ep, rec in zip(rendered, records, strict=True):
        for cam in cams:
            assert [image_sha256(f) for f in ep.frames[cam]] == rec["frame_sha256"][cam]
    # the mp4 is lossy: the decoded frames are near, not equal
    diff = np.abs(rendered[0].frames["agentview"].astype(int) - decoded[0].frames["agentview"])
    assert diff.max() > 0 and diff.mean() < 8


def test_the_oracle_reads_the_real_ring_cameras(checkpoints):
    from occbench import catalog
    from occbench.policies.univiewvla.compression import compress
    from occbench.protocol import EpisodeContext

    ck = str(checkpoints["univiewvla"])
    ctx = EpisodeContext(TASK, catalog.load(TASK))
    fixed, _ = build("univiewvla", {"checkpoint": ck, "views": "oracle:ring_120"})
    assert fixed.needs.cameras == ("agentview", "wrist", "ring_120")
    auto, _ = build("univiewvla", {"checkpoint": ck, "views": "oracle"})
    assert auto.needs.cameras == ("agentview", "wrist", *RING)
    rng = np.random.default_rng(2)
    fixed.reset(ctx)
    seen = []
    for _ in range(12):
        obs = _obs(rng, ("agentview", "wrist", "ring_120"))
        seen.append(fixed.vq.encode(torch.from_numpy(obs["ring_120"][None]))[0])
        fixed.act(obs)
    # the real frames t-k -> t (k = 10): MITC of frames 1 and 11
    want = compress(seen[1], seen[11], fixed.vq.embedding.detach(), 16)
    got = fixed.real_tokens("ring_120")
    assert torch.equal(got.codes, want.codes) and torch.equal(got.positions, want.positions)
    extra = fixed.episode_extra()
    assert extra["oracle"] == "compact" and extra["aux_tokens_per_view"] == 16
    assert [v["view"] for v in extra["views"]] == ["ring_120"]
    auto.reset(ctx)
    auto.act(_obs(rng, ("agentview", "wrist", *RING)))
    (first,) = auto.episode_extra()["views"]
    assert sorted(first["entropies"]) == sorted(RING)
    assert auto.episode_extra()["aux_tokens_per_view"] == 16
    with pytest.raises(PolicyError, match="oracle_tokens='some': only compact is trained"):
        build("univiewvla", {"checkpoint": ck, "views": "oracle", "oracle_tokens": "some"})


@pytest.mark.slow  # about 10 s: a scored episode; the oracle's ring frames are tested above
def test_scoring_the_oracle_renders_its_ring_camera(checkpoints, tmp_path):
    from occbench.eval.runner import read_records
    from occbench.eval.score import score

    score(policy="univiewvla", tasks=[TASK], episodes=1, workers=1, out=tmp_path / "o",
          policy_args={"checkpoint": str(checkpoints["univiewvla"]), "views": "oracle:ring_120"},
          max_steps=12, progress=False)  # fmt: skip
    (record,) = read_records(tmp_path / "o")
    assert record.error is None and record.steps == 12
    assert record.extra["oracle"] == "compact" and record.extra["views"][0]["view"] == "ring_120"
