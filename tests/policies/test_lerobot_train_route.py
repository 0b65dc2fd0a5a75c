"""The LeRobot training route end to end: occbench dataset -> `lerobot-train` (ACT) -> score.

LeRobot's own command trains on an occbench dataset offline (no Hub, no backbone
download: ``--policy.pretrained_backbone_weights=null``), and ``occbench score --policy
lerobot`` runs the checkpoint it wrote. Needs the ``train`` extra (accelerate).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

pytest.importorskip(
    "accelerate", reason="the LeRobot training route needs: pip install -e '.[train]'"
)

TINY_ACT = (
    "--policy.type=act",
    "--policy.device=cpu",
    "--policy.push_to_hub=false",
    "--policy.pretrained_backbone_weights=null",  # no ImageNet download: random ResNet
    "--policy.dim_model=32",
    "--policy.n_heads=2",
    "--policy.dim_feedforward=64",
    "--policy.n_encoder_layers=1",
    "--policy.n_decoder_layers=1",
    "--policy.chunk_size=10",
    "--policy.n_action_steps=10",
    "--policy.use_vae=false",
)


@pytest.mark.slow  # about a minute on two cores: a dataset, two training steps, one episode
def test_lerobot_train_act_on_an_occbench_dataset_then_score_it(tmp_path):
    from lerobot_tiny import collect_dataset

    from occbench.eval.score import score

    data = collect_dataset(tmp_path / "data", episodes=2, max_steps=16)
    train = Path(sys.executable).with_name("lerobot-train")
    out = tmp_path / "act"
    env = {
        **os.environ,
        "HF_HUB_OFFLINE": "1",
        "HF_DATASETS_OFFLINE": "1",
        "WANDB_MODE": "disabled",
    }
    proc = subprocess.run(
        [
            str(train),
            "--dataset.repo_id=occbench/tiny",
            f"--dataset.root={data}",
            "--dataset.video_backend=pyav",
            *TINY_ACT,
            f"--output_dir={out}",
            "--steps=2",
            "--batch_size=2",
            "--num_workers=0",
            "--save_freq=2",
            "--log_freq=1",
            "--wandb.enable=false",
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "step:2" in proc.stdout + proc.stderr
    model = out / "checkpoints" / "last" / "pretrained_model"
    assert json.loads((model / "config.json").read_text())["type"] == "act"
    summary = score(
        "lerobot",
        policy_args={"path": str(model)},
        tasks=("scene2_bowl",),
        episodes=1,
        max_steps=5,
        workers=1,
        out=tmp_path / "run",
        progress=False,
    )
    (line,) = (tmp_path / "run" / "episodes.jsonl").read_text().splitlines()
    record = json.loads(line)
    assert record["error"] is None, record["error"]
    assert record["steps"] == 5
    assert summary["tasks"]["scene2_bowl"]["episodes"] == 1
