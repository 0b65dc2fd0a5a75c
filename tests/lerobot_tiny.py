"""A tiny LeRobot ACT policy trained for a few steps on a tiny occbench dataset (test helper).

Nothing here is downloaded: ACT's ResNet starts from random weights. The policy is
made the way ``lerobot-train`` makes it (``make_policy`` from the dataset's metadata,
``make_pre_post_processors`` from its statistics) and saved with ``save_pretrained``.
"""

from __future__ import annotations

from pathlib import Path

TASK = "scene2_bowl"
IMAGE_SIZE = 64
CHUNK = 10


def collect_dataset(root: Path, episodes: int = 2, max_steps: int = 24) -> Path:
    """Short scripted episodes of ``TASK`` (kept when they time out), at 64 pixels."""
    from occbench.collect import scripted_demos

    scripted_demos(root, TASK, episodes, max_steps=max_steps, image_size=IMAGE_SIZE)
    return root


def tiny_act_config(**overrides: object) -> object:
    """An ACT config small enough to train on a CPU in seconds."""
    from lerobot.policies.act.configuration_act import ACTConfig

    options: dict[str, object] = dict(
        device="cpu",
        chunk_size=CHUNK,
        n_action_steps=CHUNK,
        dim_model=32,
        n_heads=2,
        dim_feedforward=64,
        n_encoder_layers=1,
        n_decoder_layers=1,
        use_vae=False,
        pretrained_backbone_weights=None,
        push_to_hub=False,
    )
    return ACTConfig(**{**options, **overrides})


def train_act(dataset_root: Path, out: Path, steps: int = 4, batch_size: int = 4) -> Path:
    """Train a tiny ACT for ``steps`` steps; save it and its processors in ``out``."""
    import torch

    from occbench.dataset.format import open_lerobot

    torch.manual_seed(0)
    config = tiny_act_config()
    fps = open_lerobot(dataset_root).fps
    dataset = open_lerobot(
        dataset_root, delta_timestamps={"action": [i / fps for i in range(CHUNK)]}
    )
    return fit_and_save(config, dataset, out, steps, batch_size)


def fit_and_save(config: object, dataset: object, out: Path, steps: int, batch_size: int) -> Path:
    """Train a LeRobot policy from ``config`` on ``dataset`` for ``steps``; save it with its
    processors in ``out`` (what ``lerobot-train`` writes)."""
    import torch
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    policy = make_policy(config, ds_meta=dataset.meta)
    preprocessor, postprocessor = make_pre_post_processors(config, dataset_stats=dataset.meta.stats)
    loader = torch.utils.data.DataLoader(dataset, batch_size=batch_size, shuffle=True)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-3)
    policy.train()
    done = 0
    while done < steps:
        for batch in loader:
            loss, _ = policy.forward(preprocessor(batch))
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            done += 1
            if done == steps:
                break
    policy.save_pretrained(out)
    preprocessor.save_pretrained(out)
    postprocessor.save_pretrained(out)
    return out
