"""A first learned policy on occbench: LeRobot ACT on scene2_bowl, trained on a CPU core.

Three steps (``bench/first_success.sh`` runs them with the collect and score around them):

- ``frames DATASET OUT.npz``: every frame re-rendered from its stored simulator state
  (``occbench.replay.render.render_episode``, each image checked against the sha256 taken
  at collection), so the policy trains on the exact renders it sees at score time, not on
  the h264-decoded video; with the states, actions and episode index.
- ``train FRAMES.npz OUT_DIR --minutes M``: ACT (``make_policy`` from the dataset's
  metadata, ResNet-18 from random weights, nothing downloaded) trained from memory on one
  thread, capped by wall-clock time; a LeRobot checkpoint (``save_pretrained`` with its
  processors, what ``occbench score --policy lerobot`` loads) every ``--save-every``
  minutes and at the end; the losses in ``losses.json`` and ``loss_act.png``. The last
  ``--holdout`` episodes are left out of training.
- ``heldout FRAMES.npz CHECKPOINT``: open-loop action error (L1 per dimension, and the
  first action of the chunk) of a checkpoint on the held-out episodes, against a constant
  action (the training set's mean action).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

CAMERAS = ("agentview", "wrist")
IMAGE = "observation.images."


def render_frames(
    dataset_root: Path, out: Path, size: int | None = None, cameras: tuple[str, ...] = CAMERAS
) -> Path:
    """Re-render every episode's frames from its states at ``size`` (default: the recorded one).

    ``cameras``: the policy's inputs in order; a ring camera (``ring_060``) is added to the
    env as the scorer adds it (``occbench.scene.ring.named``) and rendered from the same states.

    At the recorded size every image is checked against the sha256 taken at collection (a
    difference is refused); at another size the frames are what the env renders at that size
    from the same exact states, which is what the scorer gives a policy of that size.
    """
    from occbench.atomic import atomic_path
    from occbench.dataset import sidecar
    from occbench.dataset.format import episode_columns, episode_states, open_lerobot
    from occbench.replay.render import RenderPlan, render_episode
    from occbench.replay.verify import env_for
    from occbench.scene.ring import named

    spec = sidecar.read_spec(dataset_root)
    dataset = open_lerobot(dataset_root)
    env = env_for(spec, named(cameras))
    size = size or spec.image_size
    plan = RenderPlan({c: size for c in cameras})
    images, states, actions, episodes, seeds = [], [], [], [], []
    t0 = time.time()
    for record in sidecar.read_episodes(dataset_root):
        index = int(record["episode_index"])
        if size != spec.image_size:
            record = {k: v for k, v in record.items() if k != "frame_sha256"}
        rendered = render_episode(env, episode_states(dataset, index), record, plan)
        if rendered.image_mismatches:
            raise SystemExit(f"episode {index}: {rendered.first_mismatch()}")
        cols = episode_columns(dataset, index, ["observation.state", "action"])
        images.append(np.stack([rendered.images[c] for c in cameras], axis=1))
        states.append(cols["observation.state"])
        actions.append(cols["action"])
        episodes.append(np.full(len(cols["action"]), index, dtype=np.int32))
        seeds.append(record.get("seed"))
    env.close()
    with atomic_path(out) as tmp, open(tmp, "wb") as f:
        np.savez(
            f,
            images=np.concatenate(images),
            state=np.concatenate(states).astype(np.float32),
            action=np.concatenate(actions).astype(np.float32),
            episode=np.concatenate(episodes),
            seeds=np.array([-1 if s is None else s for s in seeds]),
            image_size=np.array(size),
            cameras=np.array(cameras),
        )
    n = sum(len(a) for a in actions)
    print(f"{len(actions)} episodes, {n} frames re-rendered exactly in {time.time() - t0:.0f} s")
    return out


class Frames:
    """Training frames in memory, with action chunks padded past each episode's end."""

    def __init__(self, path: Path, chunk: int, episodes: np.ndarray | None = None) -> None:
        data = np.load(path)
        keep = np.ones(len(data["episode"]), bool)
        if episodes is not None:
            keep = np.isin(data["episode"], episodes)
        self.cameras = _cameras(data)
        self.images = data["images"][keep]  # (N, cameras, H, W, 3) uint8
        self.state = data["state"][keep]
        self.action = data["action"][keep]
        self.episode = data["episode"][keep]
        self.chunk = chunk
        # index of each frame's episode end (exclusive) in the kept arrays
        ends = np.r_[np.flatnonzero(np.diff(self.episode)) + 1, len(self.episode)]
        self.end = np.repeat(ends, np.diff(np.r_[0, ends]))

    def __len__(self) -> int:
        return len(self.episode)

    def batch(self, rows: np.ndarray, images: bool = True) -> dict[str, object]:
        """A LeRobot training batch (images in [0, 1], action chunks and their pad mask)."""
        import torch

        steps = rows[:, None] + np.arange(self.chunk)[None, :]
        pad = steps >= self.end[rows][:, None]
        steps = np.minimum(steps, self.end[rows][:, None] - 1)
        out: dict[str, object] = {}
        if images:
            px = torch.from_numpy(self.images[rows]).permute(1, 0, 4, 2, 3).float() / 255
            out.update({IMAGE + c: px[i] for i, c in enumerate(self.cameras)})
        out["observation.state"] = torch.from_numpy(self.state[rows])
        out["action"] = torch.from_numpy(self.action[steps])
        out["action_is_pad"] = torch.from_numpy(pad)
        return out

    def stats(self) -> dict[str, dict[str, np.ndarray]]:
        """Normalisation statistics of these frames (images per channel), as LeRobot keeps them."""
        out = {}
        for i, c in enumerate(self.cameras):
            px = self.images[::7, i].reshape(-1, 3).astype(np.float64) / 255
            out[IMAGE + c] = _stats(px, (3, 1, 1))
        out["observation.state"] = _stats(self.state.astype(np.float64), self.state.shape[1:])
        out["action"] = _stats(self.action.astype(np.float64), self.action.shape[1:])
        return out


def _cameras(data: object) -> tuple[str, ...]:
    """The cameras of a frames file, in its image order (files before ``cameras``: CAMERAS)."""
    return tuple(str(c) for c in data["cameras"]) if "cameras" in data.files else CAMERAS


def _stats(x: np.ndarray, shape: tuple[int, ...]) -> dict[str, np.ndarray]:
    return {
        "mean": x.mean(0).reshape(shape),
        "std": x.std(0).reshape(shape),
        "min": x.min(0).reshape(shape),
        "max": x.max(0).reshape(shape),
        "count": np.array([len(x)]),
    }


def act_config(args: argparse.Namespace) -> object:
    """The ACT config trained here (ResNet-18 from random weights; no VAE: the expert is
    deterministic)."""
    from lerobot.policies.act.configuration_act import ACTConfig

    return ACTConfig(
        device="cpu",
        chunk_size=args.chunk,
        n_action_steps=1 if args.ensemble else args.action_steps,
        temporal_ensemble_coeff=0.01 if args.ensemble else None,
        dim_model=args.dim,
        n_heads=8,
        dim_feedforward=4 * args.dim,
        n_encoder_layers=args.layers,
        n_decoder_layers=1,
        use_vae=False,
        pretrained_backbone_weights=None,
        push_to_hub=False,
    )


def _features(image_size: int, cameras: tuple[str, ...] = CAMERAS) -> tuple[dict, dict]:
    from lerobot.configs.types import FeatureType, PolicyFeature

    inputs = {
        IMAGE + c: PolicyFeature(FeatureType.VISUAL, (3, image_size, image_size)) for c in cameras
    }
    inputs["observation.state"] = PolicyFeature(FeatureType.STATE, (8,))
    return inputs, {"action": PolicyFeature(FeatureType.ACTION, (7,))}


def save(policy: object, pre: object, post: object, out: Path) -> None:
    """A LeRobot checkpoint: written beside, then moved into place (a reader never sees half)."""
    import shutil

    tmp = out.with_name(out.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    policy.save_pretrained(tmp)
    pre.save_pretrained(tmp)
    post.save_pretrained(tmp)
    shutil.rmtree(out, ignore_errors=True)
    tmp.rename(out)


def _stem(backbone: object, x: object) -> object:
    """ResNet-18 up to ``layer3`` (conv1, bn1, relu, maxpool, layer1-3) of ACT's backbone."""
    for name, module in backbone.named_children():
        if name == "layer4":
            return x
        x = module(x)
    raise ValueError("backbone without layer4")


def stem_features(policy: object, pre: object, frames: Frames, chunk: int = 256) -> list:
    """Each camera's frozen ``layer3`` features of every frame (float16, computed once)."""
    import torch

    out = [[] for _ in frames.cameras]
    with torch.inference_mode():
        for lo in range(0, len(frames), chunk):
            batch = pre(frames.batch(np.arange(lo, min(lo + chunk, len(frames)))))
            for i, c in enumerate(frames.cameras):
                out[i].append(_stem(policy.model.backbone, batch[IMAGE + c]).half())
    return [torch.cat(f) for f in out]


def train(args: argparse.Namespace) -> None:
    """Train ACT from memory on one thread for ``args.minutes`` of wall clock.

    ResNet-18's stem and ``layer1``-``layer3`` keep their random initial weights (frozen,
    computed once per frame); ``layer4``, the projections and the transformer are trained.
    The saved checkpoint is an ordinary ACT: at score time it runs the whole backbone.
    """
    import torch
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    from occbench.policies.univiewvla.plots import loss_curve

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    data = np.load(args.frames)
    all_eps = np.unique(data["episode"])
    train_eps = all_eps[: len(all_eps) - args.holdout]
    frames = Frames(args.frames, args.chunk, train_eps)
    size = int(data["image_size"])
    config = act_config(args)
    config.input_features, config.output_features = _features(size, frames.cameras)
    policy = ACTPolicy(config)
    if args.init:  # fine-tune: every weight from an earlier run (its stem is this seed's too)
        from safetensors.torch import load_file

        policy.load_state_dict(load_file(args.init / "model.safetensors"))
    pre, post = make_pre_post_processors(config, dataset_stats=frames.stats())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    feats = stem_features(policy, pre, frames)
    print(f"frozen layer3 features of {len(frames)} frames in {time.time() - t0:.0f} s", flush=True)
    backbone = policy.model.backbone
    head = torch.nn.ModuleDict({"layer4": backbone.layer4})
    trainable = [p for n, p in policy.named_parameters() if not _frozen(n)]
    optimizer = torch.optim.AdamW(trainable, lr=args.lr, weight_decay=1e-4)
    log = {
        "settings": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
        "train_episodes": [int(e) for e in train_eps],
        "frames": len(frames),
        "loss": [],
        "checkpoints": [],
    }
    budget = args.minutes * 60
    step, done_s = _resume(out, log, policy, optimizer, rng)
    t0 = time.time() - done_s
    last_save = time.time()
    policy.train()
    policy.model.backbone = _Head(head)
    while True:
        elapsed = time.time() - t0
        if elapsed >= budget or step == args.steps:
            break
        warm = min(1.0, (step + 1) / max(1, args.warmup))
        # the cosine runs over the steps when they are fixed (the same schedule on a busy
        # machine as on a quiet one), over the wall clock otherwise
        frac = step / args.steps if args.steps > 0 else elapsed / budget
        lr = args.lr * warm * (0.1 + 0.9 * 0.5 * (1 + np.cos(np.pi * frac)))
        for g in optimizer.param_groups:
            g["lr"] = lr
        rows = rng.integers(0, len(frames), args.batch)
        batch = frames.batch(rows, images=False)
        batch = pre(batch)
        for i, c in enumerate(frames.cameras):
            batch[IMAGE + c] = feats[i][rows].float()
        loss, _ = policy.forward(batch)
        optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(trainable, 10.0)
        optimizer.step()
        step += 1
        log["loss"].append(round(float(loss), 5))
        if step in (10, 50, 200) or step % 1000 == 0:
            rate = step / (time.time() - t0)
            recent = np.mean(log["loss"][-100:])
            print(f"step {step} {rate:.2f} steps/s loss {recent:.4f} lr {lr:.2e}", flush=True)
        if time.time() - last_save >= args.save_every * 60:
            policy.model.backbone = backbone
            _checkpoint(policy, pre, post, out, step, time.time() - t0, log)
            _save_resume(out, step, time.time() - t0, optimizer, rng)
            policy.model.backbone = _Head(head)
            last_save = time.time()
    policy.model.backbone = backbone
    _checkpoint(policy, pre, post, out, step, time.time() - t0, log)
    (out / RESUME).unlink(missing_ok=True)
    loss_curve(log["loss"], out / "loss_act.png", f"ACT on {args.title} (L1), {step} steps")


RESUME = "resume.pt"  # training's state at its last checkpoint, gone once training ends


def _save_resume(out: Path, step: int, seconds: float, optimizer, rng) -> None:  # type: ignore[no-untyped-def]
    """What a killed run needs to go on from its last checkpoint (``last``'s weights)."""
    import torch

    state = {
        "step": step, "seconds": seconds, "optimizer": optimizer.state_dict(),
        "numpy_rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
    }  # fmt: skip
    tmp = out / (RESUME + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, out / RESUME)


def _resume(out: Path, log: dict, policy, optimizer, rng) -> tuple[int, float]:  # type: ignore[no-untyped-def]
    """Go on from a killed run's last checkpoint in ``out`` (same settings); (step, seconds).

    The weights are ``last``'s, the optimizer's moments, both random streams and the loss
    log are the run's own, so the steps after a kill are the ones the run would have taken.
    """
    path = out / RESUME
    if not path.is_file():
        return 0, 0.0
    import torch
    from safetensors.torch import load_file

    before = json.loads((out / "losses.json").read_text())
    if before["settings"] != log["settings"]:
        raise SystemExit(f"{out}: a run with other settings was stopped there; use another OUT_DIR")
    state = torch.load(path, weights_only=False)
    policy.load_state_dict(load_file(out / "last" / "model.safetensors"))
    optimizer.load_state_dict(state["optimizer"])
    rng.bit_generator.state = state["numpy_rng"]
    torch.set_rng_state(state["torch_rng"])
    log["loss"] = before["loss"][: state["step"]]
    log["checkpoints"] = [c for c in before["checkpoints"] if c["step"] <= state["step"]]
    print(f"resumed at step {state['step']} ({state['seconds'] / 60:.1f} min in)", flush=True)
    return int(state["step"]), float(state["seconds"])


def _frozen(name: str) -> bool:
    return name.startswith("model.backbone.") and not name.startswith("model.backbone.layer4.")


def _Head(head: object) -> object:  # noqa: N802
    """ACT's backbone in training: ``layer4`` on stored ``layer3`` features."""
    import torch

    class Head(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.head = head

        def forward(self, x: object) -> dict:
            return {"feature_map": self.head["layer4"](x)}

    return Head()


def _checkpoint(policy, pre, post, out: Path, step: int, seconds: float, log: dict) -> None:
    from occbench.atomic import write_atomic

    save(policy, pre, post, out / f"step_{step:06d}")
    save(policy, pre, post, out / "last")
    log["checkpoints"].append(
        {"step": step, "seconds": round(seconds), "loss100": float(np.mean(log["loss"][-100:]))}
    )
    log["steps"], log["seconds"] = step, round(seconds)
    write_atomic(out / "losses.json", json.dumps(log))
    print(f"checkpoint step {step} at {seconds / 60:.1f} min", flush=True)


def heldout(args: argparse.Namespace) -> None:
    """Open-loop action error of a checkpoint on the held-out episodes vs the mean action."""
    import torch

    from occbench.policies.lerobot_adapter import LeRobotPolicy

    torch.set_num_threads(args.threads)
    adapter = LeRobotPolicy(LeRobotPolicy.Config(path=Path(args.checkpoint)))
    policy, pre = adapter.policy, adapter.preprocessor
    chunk = policy.config.chunk_size
    data = np.load(args.frames)
    eps = np.unique(data["episode"])
    train_set = Frames(args.frames, chunk, eps[: len(eps) - args.holdout])
    test = Frames(args.frames, chunk, eps[len(eps) - args.holdout :])
    mean = train_set.action.mean(0)
    errs, first, const, const_first = [], [], [], []
    with torch.inference_mode():
        for lo in range(0, len(test), 64):
            rows = np.arange(lo, min(lo + 64, len(test)))
            batch = test.batch(rows)
            target, pad = batch.pop("action").numpy(), batch.pop("action_is_pad").numpy()
            pred = policy.predict_action_chunk(pre(batch))
            pred = adapter.postprocessor(pred).numpy()
            ok = ~pad[..., None]
            errs.append((np.abs(pred - target) * ok).sum((0, 1)) / ok.sum())
            const.append((np.abs(mean - target) * ok).sum((0, 1)) / ok.sum())
            first.append(np.abs(pred[:, 0] - target[:, 0]).mean(0))
            const_first.append(np.abs(mean - target[:, 0]).mean(0))
    report = {
        "checkpoint": str(args.checkpoint),
        "heldout_episodes": [int(e) for e in eps[len(eps) - args.holdout :]],
        "frames": len(test),
        "l1_chunk_per_dim": np.mean(errs, 0).round(4).tolist(),
        "l1_chunk_const_per_dim": np.mean(const, 0).round(4).tolist(),
        "l1_first_per_dim": np.mean(first, 0).round(4).tolist(),
        "l1_first_const_per_dim": np.mean(const_first, 0).round(4).tolist(),
    }
    for k in ("l1_chunk", "l1_chunk_const", "l1_first", "l1_first_const"):
        report[k] = round(float(np.mean(report[k + "_per_dim"])), 4)
    print(json.dumps(report, indent=1))
    if args.out:
        Path(args.out).write_text(json.dumps(report, indent=1) + "\n")


def closed_loop(args: argparse.Namespace) -> None:
    """Closed-loop success of a checkpoint from freshly sampled layouts (seeds ``--seed`` on),
    none of them a scored init state: a check during training that spends no scored episode."""
    import torch

    from occbench.env import OccEnv
    from occbench.eval.episode import EpisodeSpec, run_episode
    from occbench.policies.lerobot_adapter import LeRobotPolicy

    torch.set_num_threads(args.threads)
    options = {"path": Path(args.checkpoint)}
    policy = LeRobotPolicy(LeRobotPolicy.Config(**options))
    if args.ensemble is not None or args.action_steps is not None:
        config = policy.policy.config
        if args.ensemble:
            config.n_action_steps, config.temporal_ensemble_coeff = 1, args.ensemble
        else:
            config.temporal_ensemble_coeff = None
            config.n_action_steps = args.action_steps or config.n_action_steps
        policy.policy.__init__(config)  # rebuild the queue / ensembler for the new setting
        policy.policy.load_state_dict(
            LeRobotPolicy(LeRobotPolicy.Config(**options)).policy.state_dict()
        )
        policy.policy.eval()
    needs = policy.needs
    env = OccEnv(args.task, cameras=needs.cameras, image_size=needs.image_size)
    wins = 0
    for i in range(args.episodes):
        spec = EpisodeSpec(args.task, i, None, args.seed + i, args.max_steps)  # type: ignore[arg-type]
        record = run_episode(env, policy, spec, step_timeout=0)
        wins += record.success
        print(
            f"seed {spec.seed}: {'success' if record.success else 'fail'} "
            f"in {record.steps} steps {record.error or ''}",
            flush=True,
        )
    env.close()
    print(f"{wins}/{args.episodes} successes")


def plot(args: argparse.Namespace) -> None:
    """``loss_act.png`` from a run's ``losses.json`` (also of a run stopped early)."""
    from occbench.policies.univiewvla.plots import loss_curve

    log = json.loads((args.ckpt / "losses.json").read_text())
    title = f"ACT on scene2_bowl (L1, normalised actions), {log['steps']} steps"
    loss_curve(log["loss"][: log["steps"]], args.out, title)


def main(argv: list[str] | None = None) -> int:
    """Command line: frames, train or heldout."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    f = sub.add_parser("frames")
    f.add_argument("dataset", type=Path)
    f.add_argument("out", type=Path)
    f.add_argument("--size", type=int, help="image size (default: the recorded one)")
    f.add_argument(
        "--cameras", default=",".join(CAMERAS), help="the policy's cameras, comma-separated"
    )
    t = sub.add_parser("train")
    t.add_argument("frames", type=Path)
    t.add_argument("out", type=Path)
    t.add_argument("--minutes", type=float, default=80)
    t.add_argument("--steps", type=int, default=-1, help="stop after this many steps too")
    t.add_argument("--save-every", type=float, default=10)
    t.add_argument("--init", type=Path, help="a checkpoint whose weights training starts from")
    t.add_argument("--warmup", type=int, default=200, help="steps of linear learning-rate warm-up")
    t.add_argument("--batch", type=int, default=8)
    t.add_argument("--lr", type=float, default=2e-4)
    t.add_argument("--chunk", type=int, default=20)
    t.add_argument("--action-steps", type=int, default=10)
    t.add_argument("--ensemble", action="store_true")
    t.add_argument("--dim", type=int, default=256)
    t.add_argument("--layers", type=int, default=4)
    t.add_argument("--holdout", type=int, default=10)
    t.add_argument("--threads", type=int, default=1)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--title", default="scene2_bowl", help="the task named on the loss plot")
    h = sub.add_parser("heldout")
    h.add_argument("frames", type=Path)
    h.add_argument("checkpoint", type=Path)
    h.add_argument("--holdout", type=int, default=10)
    h.add_argument("--threads", type=int, default=1)
    h.add_argument("--out", type=Path)
    c = sub.add_parser("closed")
    c.add_argument("checkpoint", type=Path)
    c.add_argument("--task", default="scene2_bowl")
    c.add_argument("--episodes", type=int, default=5)
    c.add_argument("--seed", type=int, default=500000)
    c.add_argument("--max-steps", type=int, default=180)
    c.add_argument("--ensemble", type=float, help="temporal ensembling coefficient")
    c.add_argument("--action-steps", type=int, help="actions run per chunk")
    c.add_argument("--threads", type=int, default=1)
    g = sub.add_parser("plot")
    g.add_argument("ckpt", type=Path)
    g.add_argument("out", type=Path)
    args = p.parse_args(argv)
    if args.cmd == "frames":
        if not (args.dataset / "meta" / "info.json").is_file():
            print(f"{args.dataset}: not an occbench dataset", file=sys.stderr)
            return 2
        cameras = tuple(c.strip() for c in args.cameras.split(",") if c.strip())
        render_frames(args.dataset, args.out, args.size, cameras)
    elif args.cmd == "train":
        train(args)
    elif args.cmd == "closed":
        closed_loop(args)
    elif args.cmd == "plot":
        plot(args)
    else:
        heldout(args)
    return 0


if __name__ == "__main__":
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    sys.exit(main())
