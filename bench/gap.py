"""One arm of the occlusion gap (issue 30): train LeRobot ACT on one task and input set, score it.

    bench/gap.sh --task scene2_bowl --inputs two|three|twin [--look lite|libero] [--out DIR]

Input sets (``occbench.eval.gap``'s arms):

- ``two``: agent view + wrist, on the task;
- ``three``: agent view + wrist + the task's best fixed ring view (``suite.json``'s
  ``best_view`` of the look, ``occbench.best_view.best_view``), trained and scored with it;
- ``twin``: agent view + wrist, on the task's unoccluded twin (``twin-lite/<stem>`` or
  ``twin/<stem>``, ``tasks/twins/``).

Steps, each skipped when its output is there (rerun the same command to resume; a
training cut short starts again): demonstrations of the scripted expert from freshly
sampled layouts (``--init sampled``, seeds ``SEED`` on: the scored init states are
seeds 0..49, so no scored layout is a training layout; ``two`` and ``three`` share one
dataset), frames re-rendered from the stored states for the arm's cameras
(``bench/first_success.py frames``), ACT from random weights (``first_success.py train``),
the held-out open-loop error, the checkpoint scored over the look's init states
(``occbench score --policy lerobot``), and a row on the experiment board of the task
(``BOARD/<suite>-<stem>``: a board ranks one suite's task set, so Twin rows have their own)
with its recipe, dataset and frames sha256, training steps and wall times in
``recipes.json`` beside the rows and a table under the board's README.

Layout: ``OUT/<look suite>/<stem>/data`` (the task's demonstrations),
``OUT/<look suite>/<stem>/<arm>/`` (frames, ckpt, policy, ``score/`` as
``occbench.eval.gap.run_dir`` says, ``gap.log``, ``steps.json``), ``OUT/boards/``. Then
``tools/gap_table.py OUT`` writes the gap table.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import importlib.util
import json
import shutil
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from occbench.atomic import write_atomic
from occbench.eval.gap import ARMS, run_dir

HERE = Path(__file__).resolve().parent
LOOKS = {"lite": "occlusion-lite", "libero": "occlusion"}
BASE_CAMERAS = ("agentview", "wrist")
COLLECT_SIZE = 96


@dataclass(frozen=True)
class Recipe:
    """What one arm is trained and scored with (the board's recipe record).

    Attributes:
        demos: scripted-expert demonstrations (sampled layouts, seeds ``seed`` on).
        seed: the first demonstration's layout seed.
        size: image size the policy sees (frames re-rendered, scored at it).
        minutes: training wall-clock cap (a safety stop: arms are compared at equal steps,
            so it is set far beyond what ``steps`` takes on a loaded core).
        steps: training steps (-1: train until ``minutes``). A fixed count, not a wall-clock
            budget, so arms trained on a busy machine get the same training as on a quiet one.
        batch: training batch size.
        chunk: ACT's action chunk.
        lr: peak learning rate.
        holdout: demonstrations kept out of training (open-loop error; 0: none).
        ensemble: temporal ensembling coefficient at score time (0: chunks of action_steps).
        action_steps: actions run per chunk without ensembling.
        episodes: scored episodes (init states 0..episodes-1).
        threads: torch threads.
        workers: scoring's episodes at once.
        step_timeout: seconds a policy step may take in scoring before its episode is lost.
    """

    demos: int = 100
    seed: int = 100000
    size: int = 64
    minutes: float = 600.0
    steps: int = 3000
    batch: int = 16
    chunk: int = 20
    lr: float = 2e-4
    holdout: int = 10
    ensemble: float = 0.01
    action_steps: int = 10
    episodes: int = 50
    threads: int = 1
    workers: int = 1
    step_timeout: float = 60.0


class UsageError(ValueError):
    """Bad input (exit 2): a task without a twin or best view, an arm resumed with another
    recipe."""


def _first_success():
    spec = importlib.util.spec_from_file_location("first_success", HERE / "first_success.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def twin_suite(look_suite: str) -> str:
    """The companion suite of unoccluded twins of a look (``occlusion-lite``: ``twin-lite``)."""
    from occbench import catalog

    for name in catalog.companion_suites():
        if catalog.suite_meta(name).get("twin_of") == look_suite:
            return name
    raise UsageError(f"no twin suite of {look_suite} (tasks/twins/suite.json)")


def arm_task(stem: str, look_suite: str, arm: str) -> tuple[str, str]:
    """The arm's task id and its suite (``twin``: the twin's)."""
    from occbench import catalog

    suite = twin_suite(look_suite) if arm == "twin" else look_suite
    found = catalog.suite(suite)
    task = found.task_id(stem)
    if task not in found.task_files():
        why = catalog.suite_meta(suite).get("no_twin", {}).get(stem, "")
        raise UsageError(f"{suite} has no task {stem}" + (f" ({why})" if why else ""))
    return task, suite


def arm_cameras(task: str, arm: str) -> tuple[str, ...]:
    """The arm's cameras, in the policy's input order."""
    if arm == "three":
        from occbench.best_view import BestViewError, best_view

        try:
            return (*BASE_CAMERAS, best_view(task))
        except BestViewError as exc:
            raise UsageError(str(exc)) from None
    return BASE_CAMERAS


def tree_sha256(folder: Path) -> str:
    """sha256 over a folder's files (relative path and bytes, in sorted order)."""
    h = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        h.update(path.relative_to(folder).as_posix().encode() + b"\0")
        h.update(hashlib.sha256(path.read_bytes()).digest())
    return h.hexdigest()


class _Tee:
    def __init__(self, *streams):  # type: ignore[no-untyped-def]
        self.streams = streams

    def write(self, text: str) -> int:
        for s in self.streams:
            s.write(text)
            s.flush()
        return len(text)

    def flush(self) -> None:
        for s in self.streams:
            s.flush()


class Arm:
    """One (task, look, input set): its folders, its steps and their progress file."""

    def __init__(self, out: Path, stem: str, look: str, arm: str, recipe: Recipe) -> None:
        self.out, self.stem, self.arm, self.recipe = Path(out), stem, arm, recipe
        self.look = LOOKS[look]
        self.task, self.suite = arm_task(stem, self.look, arm)
        self.cameras = arm_cameras(self.task, arm)
        base = self.out / self.look / stem
        self.data = base / ("data-twin" if arm == "twin" else "data")
        self.dir = base / arm
        self.frames = self.dir / f"frames{recipe.size}.npz"
        self.ckpt = self.dir / "ckpt"
        self.policy = self.dir / "policy"
        self.score = run_dir(self.out, self.look, stem, arm)
        self.board = self.out / "boards" / f"{self.suite.replace('/', '-')}-{stem}"
        self.progress = self.dir / "steps.json"

    def done(self) -> dict:
        """The finished steps: name -> seconds and when."""
        return json.loads(self.progress.read_text()) if self.progress.is_file() else {}

    def step(self, name: str, finished: bool, fn) -> None:  # type: ignore[no-untyped-def]
        """Run ``fn`` unless ``finished``; record its wall time."""
        if finished:
            print(f"[{time.strftime('%H:%M:%S')}] {name}: done already, skipped", flush=True)
            return
        print(f"[{time.strftime('%H:%M:%S')}] {name}", flush=True)
        t0 = time.time()
        code = fn()
        if code:
            raise SystemExit(f"gap: {name} failed (exit {code}); see {self.dir / 'gap.log'}")
        done = self.done()
        done[name] = {"seconds": round(time.time() - t0, 1), "at": time.strftime("%FT%T")}
        write_atomic(self.progress, json.dumps(done, indent=1) + "\n")

    def check_recipe(self) -> None:
        """Refuse to resume an arm begun with another recipe (its ``recipe.json``)."""
        path = self.dir / "recipe.json"
        mine = {"task": self.task, "cameras": list(self.cameras), **asdict(self.recipe)}
        if path.is_file():
            theirs = json.loads(path.read_text())
            differ = sorted(k for k in mine.keys() | theirs.keys() if mine.get(k) != theirs.get(k))
            if differ:
                raise UsageError(
                    f"{self.dir} was begun with another recipe ({', '.join(differ)} differ): "
                    "rerun with its settings, or give another --out"
                )
        else:
            write_atomic(path, json.dumps(mine, indent=1) + "\n")

    def run(self) -> Path:
        """Every step of the arm; the board row's file."""
        self.dir.mkdir(parents=True, exist_ok=True)
        self.check_recipe()
        with open(self.dir / "gap.log", "a") as log, contextlib.redirect_stdout(
            _Tee(sys.stdout, log)
        ), contextlib.redirect_stderr(_Tee(sys.stderr, log)):  # fmt: skip
            print(f"== {self.task} {self.arm} ({', '.join(self.cameras)}): {asdict(self.recipe)}")
            return self._steps()

    def _steps(self) -> Path:
        from occbench.cli import main as occbench

        r, fs = self.recipe, _first_success()
        self.step("collect", (self.data / "meta" / "info.json").is_file(), lambda: occbench([
            "collect", "--task", self.task, "--device", "scripted", "--episodes", str(r.demos),
            "--init", "sampled", "--seed", str(r.seed), "--view", "none",
            "--image-size", str(COLLECT_SIZE), "--out", str(self.data),
        ]))  # fmt: skip
        self.step("frames", self.frames.is_file(), lambda: fs.main([
            "frames", str(self.data), str(self.frames), "--size", str(r.size),
            "--cameras", ",".join(self.cameras),
        ]))  # fmt: skip
        self.step("train", "train" in self.done(), lambda: fs.main([
            "train", str(self.frames), str(self.ckpt), "--minutes", str(r.minutes),
            "--steps", str(r.steps), "--batch", str(r.batch), "--chunk", str(r.chunk),
            "--holdout", str(r.holdout), "--threads", str(r.threads), "--lr", str(r.lr),
            "--title", self.task,
        ]))  # fmt: skip
        if r.holdout:
            self.step("heldout", (self.dir / "heldout.json").is_file(), lambda: fs.main([
                "heldout", str(self.frames), str(self.ckpt / "last"),
                "--holdout", str(r.holdout), "--threads", str(r.threads),
                "--out", str(self.dir / "heldout.json"),
            ]))  # fmt: skip
        self.step("policy", (self.policy / "config.json").is_file(), self._policy)
        self.step("score", (self.score / "summary.json").is_file(), lambda: occbench([
            "score", "--policy", "lerobot", "--policy-arg", f"path={self.policy}",
            "--tasks", self.task, "--episodes", str(r.episodes), "--workers", str(r.workers),
            "--step-timeout", str(r.step_timeout), "--out", str(self.score),
            *(["--resume"] if (self.score / "run.json").is_file() else []),
        ]))  # fmt: skip
        return self._board(occbench)

    def _policy(self) -> int:
        """The scored checkpoint: the last one, its inference set to the recipe's."""
        tmp = self.policy.with_name("policy.tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(self.ckpt / "last", tmp)
        config = json.loads((tmp / "config.json").read_text())
        config["temporal_ensemble_coeff"] = self.recipe.ensemble or None
        config["n_action_steps"] = 1 if self.recipe.ensemble else self.recipe.action_steps
        (tmp / "config.json").write_text(json.dumps(config, indent=4))
        shutil.rmtree(self.policy, ignore_errors=True)
        tmp.rename(self.policy)
        return 0

    def name(self) -> str:
        """The board row: recipe in short."""
        inputs = {"two": "Two-Camera", "three": "Three-Camera", "twin": "Twin"}[self.arm]
        return f"ACT {inputs} ({', '.join(self.cameras)}; {self.recipe.size}px, bench/gap.sh)"

    def record(self) -> dict:
        """The row's recipe record: command, recipe, hashes, steps and wall times."""
        losses = json.loads((self.ckpt / "losses.json").read_text())
        r = self.recipe
        return {
            "row": self.name(),
            "task": self.task,
            "arm": self.arm,
            "cameras": list(self.cameras),
            "command": f"bench/gap.sh --task {self.stem} --inputs {self.arm} "
            f"--look {next(k for k, v in LOOKS.items() if v == self.look)} "
            + " ".join(f"--{k.replace('_', '-')} {v}" for k, v in asdict(r).items()),
            "recipe": asdict(r),
            "dataset_sha256": tree_sha256(self.data),
            "frames_sha256": hashlib.sha256(self.frames.read_bytes()).hexdigest(),
            "training_steps": losses["steps"],
            "training_seconds": losses["seconds"],
            "wall_seconds": {k: v["seconds"] for k, v in self.done().items()},
            "policy": f"--policy lerobot --policy-arg path={self.policy}",
        }

    def _board(self, occbench) -> Path:  # type: ignore[no-untyped-def]
        self.board.mkdir(parents=True, exist_ok=True)
        if not (self.board / "board.json").is_file():
            doc = {"episodes": self.recipe.episodes, "suite": self.suite, "tasks": [self.task]}
            write_atomic(self.board / "board.json", json.dumps(doc) + "\n")
        code = occbench([
            "leaderboard", "add", str(self.score), "--root", str(self.board),
            "--episodes", str(self.recipe.episodes), "--replace", "--name", self.name(),
        ])  # fmt: skip
        if code:
            raise SystemExit(f"gap: the board refused {self.score} (exit {code})")
        recipes_path = self.board / "recipes.json"
        recipes = json.loads(recipes_path.read_text()) if recipes_path.is_file() else {}
        recipes[self.name()] = self.record()
        write_atomic(recipes_path, json.dumps(recipes, indent=1, sort_keys=True) + "\n")
        occbench(["leaderboard", "build", "--root", str(self.board)])
        with open(self.board / "README.md", "a") as readme:
            readme.write("\n" + recipes_table(recipes))
        print(f"[{time.strftime('%H:%M:%S')}] done: {self.board / 'README.md'}", flush=True)
        return self.board


def recipes_table(recipes: dict) -> str:
    """The board README's recipe table (build rewrites README.md; this follows it)."""
    lines = [
        "## Recipes (bench/gap.sh)",
        "",
        "| row | task | training steps | training wall (s) | dataset sha256 | command |",
        "|---|---|---|---|---|---|",
    ]
    for name, rec in sorted(recipes.items()):
        lines.append(
            f"| {name} | {rec['task']} | {rec['training_steps']} | {rec['training_seconds']} "
            f"| {rec['dataset_sha256'][:12]} | `{rec['command']}` |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Command line: one arm, every step."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", required=True, help="a task's file stem (scene2_bowl)")
    p.add_argument("--inputs", required=True, choices=ARMS)
    p.add_argument("--look", default="lite", choices=sorted(LOOKS))
    p.add_argument("--out", type=Path, default=Path("out/gap"))
    for key, value in asdict(Recipe()).items():
        p.add_argument(f"--{key.replace('_', '-')}", type=type(value), default=value)
    args = p.parse_args(argv)
    recipe = Recipe(**{k: getattr(args, k) for k in asdict(Recipe())})
    if recipe.holdout >= recipe.demos:
        p.error(f"--holdout {recipe.holdout} leaves no demonstration of {recipe.demos} to train")
    try:
        Arm(args.out, args.task, args.look, args.inputs, recipe).run()
    except UsageError as exc:
        print(f"gap: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
