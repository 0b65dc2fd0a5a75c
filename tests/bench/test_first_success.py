"""bench/first_success.py: training frames, their action chunks, and the frozen stem."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _module():
    spec = importlib.util.spec_from_file_location("first_success", ROOT / "bench/first_success.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _frames_file(path: Path, lengths: tuple[int, ...], size: int = 32) -> Path:
    n = sum(lengths)
    rng = np.random.default_rng(0)
    np.savez(
        path,
        images=rng.integers(0, 255, (n, 2, size, size, 3), dtype=np.uint8),
        state=rng.normal(size=(n, 8)).astype(np.float32),
        action=np.arange(n * 7, dtype=np.float32).reshape(n, 7),
        episode=np.repeat(np.arange(len(lengths)), lengths).astype(np.int32),
        seeds=np.arange(len(lengths)),
        image_size=np.array(size),
    )
    return path


def test_chunks_stop_at_their_episode_and_are_padded(tmp_path):
    fs = _module()
    frames = fs.Frames(_frames_file(tmp_path / "f.npz", (5, 4)), chunk=3)
    batch = frames.batch(np.array([3, 5, 8]))
    actions, pad = batch["action"].numpy(), batch["action_is_pad"].numpy()
    # frame 3 of episode 0 (frames 0-4): frames 3, 4, then padding repeating frame 4
    assert actions[0, :, 0].tolist() == [21.0, 28.0, 28.0]
    assert pad[0].tolist() == [False, False, True]
    # frame 5 starts episode 1: never reads episode 0
    assert actions[1, :, 0].tolist() == [35.0, 42.0, 49.0] and not pad[1].any()
    assert pad[2].tolist() == [False, True, True]
    assert batch["observation.images.wrist"].shape == (3, 3, 32, 32)
    assert float(batch["observation.images.agentview"].max()) <= 1.0


def test_holdout_episodes_are_left_out(tmp_path):
    fs = _module()
    frames = fs.Frames(_frames_file(tmp_path / "f.npz", (5, 4, 6)), chunk=2, episodes=[0, 2])
    assert len(frames) == 11 and set(frames.episode.tolist()) == {0, 2}
    # the last frame of the kept episode 0 ends its chunk there, not at episode 2's start
    assert frames.batch(np.array([4]))["action_is_pad"].numpy().tolist() == [[False, True]]


@pytest.mark.slow
def test_training_keeps_the_stem_and_trains_layer4(tmp_path):
    import torch
    from lerobot.policies.act.modeling_act import ACTPolicy

    fs = _module()
    path = _frames_file(tmp_path / "f.npz", (6, 6, 6))
    out = tmp_path / "ckpt"
    args = "train F O --steps 3 --batch 4 --chunk 4 --dim 32 --layers 1 --holdout 1".split()
    args += ["--lr", "1e-2", "--action-steps", "4"]
    args[1:3] = [str(path), str(out)]
    assert fs.main(args) == 0
    log = json.loads((out / "losses.json").read_text())
    assert log["steps"] == 3 and len(log["loss"]) == 3 and log["train_episodes"] == [0, 1]
    trained = ACTPolicy.from_pretrained(out / "last").model.backbone.state_dict()
    torch.manual_seed(0)  # train's seed: the same initial weights
    config = fs.act_config(
        fs.argparse.Namespace(chunk=4, ensemble=False, action_steps=4, dim=32, layers=1)
    )
    config.input_features, config.output_features = fs._features(32)
    initial = ACTPolicy(config).model.backbone.state_dict()
    assert torch.equal(trained["layer3.1.conv2.weight"], initial["layer3.1.conv2.weight"])
    assert torch.equal(trained["conv1.weight"], initial["conv1.weight"])
    assert not torch.equal(trained["layer4.1.conv2.weight"], initial["layer4.1.conv2.weight"])


def test_a_killed_training_goes_on_from_its_last_checkpoint_as_if_never_stopped(tmp_path, capsys):
    """A run stopped after its step-2 checkpoint and run again ends with the weights and
    losses of the run that was never stopped (optimizer moments and random streams kept);
    the cosine runs over the fixed steps, so the wall clock changes nothing."""
    import torch
    from safetensors.torch import load_file

    fs = _module()
    path = _frames_file(tmp_path / "f.npz", (6, 6, 6))

    def args(out):
        a = "train F O --steps 5 --batch 4 --chunk 4 --dim 32 --layers 1 --holdout 1".split()
        a[1:3] = [str(path), str(out)]
        return a + ["--lr", "1e-2", "--action-steps", "4", "--save-every", "0", "--warmup", "2"]

    assert fs.main(args(tmp_path / "whole")) == 0
    killed = tmp_path / "killed"
    real = fs._save_resume

    def stop_after_two(out, step, *rest):
        real(out, step, *rest)
        if step == 2:
            raise KeyboardInterrupt

    fs._save_resume = stop_after_two
    with pytest.raises(KeyboardInterrupt):
        fs.main(args(killed))
    assert (killed / fs.RESUME).is_file()
    fs._save_resume = real
    capsys.readouterr()
    assert fs.main(args(killed)) == 0
    assert "resumed at step 2" in capsys.readouterr().out  # not trained again from step 0
    assert not (killed / fs.RESUME).exists()  # gone once training ends
    whole, again = (
        json.loads((d / "losses.json").read_text()) for d in (tmp_path / "whole", killed)
    )
    assert again["steps"] == 5 and again["loss"] == whole["loss"]
    a, b = (load_file(d / "last" / "model.safetensors") for d in (tmp_path / "whole", killed))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
