"""A dataset in LeRobot's LIBERO layout, written from occbench frames, and an ACT trained on it.

The layout is that of LeRobot's LIBERO datasets: ``observation.images.image`` (agent
view) and ``observation.images.image2`` (wrist) at 256 x 256 as LeRobot's LIBERO env
and ``LiberoProcessorStep`` present them, ``observation.state`` (8) and ``action`` (7).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from occbench.dataset.conventions import LIBERO

SIZE = LIBERO.image_size
CHUNK = 10
STATE_NAMES = ["x", "y", "z", "axis_angle1", "axis_angle2", "axis_angle3", "gripper", "gripper"]


def features() -> dict:
    """LeRobot's LIBERO dataset features (images as images, not videos)."""
    image = {"dtype": "image", "shape": (SIZE, SIZE, 3), "names": ["height", "width", "channel"]}
    return {
        "observation.images.image": image,
        "observation.images.image2": dict(image),
        "observation.state": {"dtype": "float32", "shape": (8,), "names": STATE_NAMES},
        "action": {"dtype": "float32", "shape": (7,), "names": ["actions"] * 7},
    }


def write_dataset(root: Path, task: str | Path, episodes: int = 2, steps: int = 8) -> Path:
    """Short random-action episodes of ``task``, stored in LeRobot's LIBERO layout."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from occbench.env import OccEnv

    ds = LeRobotDataset.create(
        "occbench/libero_layout", fps=20, features=features(), root=root,
        robot_type="panda", use_videos=False,
    )
    env = OccEnv(task, cameras=("agentview", "wrist"), image_size=SIZE)
    rng = np.random.default_rng(0)
    for ep in range(episodes):
        obs, _ = env.reset(seed=ep)
        for _ in range(steps):
            action = rng.uniform(-0.3, 0.3, size=7)
            frame = LIBERO.frame(obs)
            frame["observation.state"] = frame["observation.state"].astype(np.float32)
            frame["action"] = action.astype(np.float32)
            frame["task"] = env.problem.language or "do the task"
            ds.add_frame(frame)
            obs, *_ = env.step(action)
        ds.save_episode()
    env.close()
    ds.finalize()
    return root


def train_act(dataset_root: Path, out: Path, steps: int = 3, batch_size: int = 2) -> Path:
    """A tiny ACT trained for ``steps`` steps on the dataset; saved with its processors."""
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot_tiny import fit_and_save

    torch.manual_seed(0)
    config = ACTConfig(
        device="cpu", chunk_size=CHUNK, n_action_steps=CHUNK, dim_model=32, n_heads=2,
        dim_feedforward=64, n_encoder_layers=1, n_decoder_layers=1, use_vae=False,
        pretrained_backbone_weights=None, push_to_hub=False,
    )
    dataset = LeRobotDataset(
        "occbench/libero_layout", root=dataset_root,
        delta_timestamps={"action": [i / 20 for i in range(CHUNK)]},
    )
    return fit_and_save(config, dataset, out, steps, batch_size)
