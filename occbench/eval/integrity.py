"""What a finished run's own files must agree on, checked without re-running it.

The runner writes a run's settings and manifest (``run.json``) and its records
(``episodes.jsonl``) together, so in an honest run: each (task, episode) has one
record, from the protocol's init state and seed; no record took more steps than its
task's max steps, and a failure without an error took exactly that many; a record
succeeds only if every atom of its task's goal holds and no error ended it; the
settings and the manifest say the same; a policy registered as reading the
simulator (under the run's options, where it builds here) is marked privileged; and an
unprivileged policy ran in its own process (``isolation``). A forgery consistent in all
of these is only caught by re-running episodes (``occbench.eval.verify``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from occbench import catalog, protocol
from occbench.eval.episode import EpisodeRecord
from occbench.eval.errors import SubmissionError
from occbench.eval.runner import EPISODES_FILE, RUN_FILE


def goal_atoms(task: str) -> tuple[str, ...]:
    """The names of a task's goal atoms, as a record's ``subgoals`` carries them."""
    return tuple(dict.fromkeys(str(p) for p in catalog.load(task).goal))


_TYPES: dict[str, tuple[type, ...]] = {
    "task": (str,),
    "episode": (int,),
    "init_index": (int,),
    "seed": (int,),
    "success": (bool,),
    "steps": (int,),
    "wall_s": (int, float),
    "subgoals": (dict,),
    "clipped_actions": (int,),
}


def read_json_object(path: Path, what: str, missing: str | None = None) -> dict[str, Any]:
    """A run's JSON file as a dict, or SubmissionError prefixed ``what`` (``missing``: the
    message when the file is not there; default ``what: no NAME``)."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise SubmissionError(missing or f"{what}: no {path.name}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise SubmissionError(f"{what}: {path.name} is not readable JSON ({exc})") from None
    if not isinstance(data, dict):
        raise SubmissionError(f"{what}: {path.name} is not a JSON object")
    return data


def read_records(run_dir: Path) -> list[EpisodeRecord]:
    """Every line of a run's ``episodes.jsonl`` as a record; refuses a line that is not one."""
    return read_record_file(run_dir / EPISODES_FILE, f"{run_dir}: {EPISODES_FILE}")


def read_record_file(path: Path, label: str) -> list[EpisodeRecord]:
    """Every line of a records file (a run's, or a board row's copy) as a record; ``label``
    names the file in a refusal."""
    try:
        lines = path.read_text().splitlines()
    except FileNotFoundError:
        return []
    except (OSError, UnicodeDecodeError) as exc:
        raise SubmissionError(f"{label} is not readable ({exc})") from None
    records = []
    for n, line in enumerate(lines, 1):
        where = f"{label} line {n}"
        try:
            data = json.loads(line)
        except (json.JSONDecodeError, RecursionError):
            raise SubmissionError(f"{where} is not JSON") from None
        if not isinstance(data, dict):
            raise SubmissionError(f"{where} is not a JSON object")
        for key, kinds in _TYPES.items():
            value = data.get(key)
            if not isinstance(value, kinds) or (bool not in kinds and isinstance(value, bool)):
                raise SubmissionError(f"{where}: {key} is {value!r}, not a {kinds[0].__name__}")
        for key in ("steps", "clipped_actions"):
            if data[key] < 0:
                raise SubmissionError(f"{where}: {key} is {data[key]}, not a count (0 or more)")
        if not 0 <= data["wall_s"] < math.inf:
            raise SubmissionError(
                f"{where}: wall_s is {data['wall_s']!r}, not a duration (0 or more)"
            )
        if data.get("error") is not None and not isinstance(data["error"], str):
            raise SubmissionError(f"{where}: error is {data['error']!r}, not text or null")
        if not all(isinstance(v, bool) for v in data["subgoals"].values()):
            raise SubmissionError(f"{where}: subgoals are not all true or false")
        records.append(EpisodeRecord.from_json(data))
    return records


def check_settings(run_dir: Path, settings: dict[str, Any], manifest: dict[str, Any]) -> None:
    """Refuse a ``run.json`` whose settings and manifest disagree (one of them was edited)."""
    proto, policy = manifest.get("protocol"), manifest.get("policy")
    if not isinstance(proto, dict) or not isinstance(policy, dict):
        raise SubmissionError(f"{run_dir}: {RUN_FILE}'s manifest has no protocol or no policy")
    pairs = (
        ("episodes", "episodes_per_task", proto),
        ("seed", "seed", proto),
        ("max_steps", "max_steps", proto),
        ("step_timeout", "step_timeout_s", proto),
        ("policy", "name", policy),
        ("policy_args", "options", policy),
        ("isolation", "isolation", policy),
    )
    seed = settings.get("seed")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise SubmissionError(f"{run_dir}: {RUN_FILE}'s settings say seed {seed!r}, not a seed")
    for key, their_key, section in pairs:
        mine, theirs = settings.get(key), section.get(their_key)
        if mine != theirs:
            raise SubmissionError(
                f"{run_dir}: {RUN_FILE}'s settings say {key} {mine}, its manifest says "
                f"{theirs}: the two were written together, so one of them was edited"
            )


def registered_needs(name: str, options: dict[str, Any]) -> Any:
    """What the policy ``name`` declares it reads under ``options``: a registered one (or its
    entry point's import path), or a class at an import path that imports here (installed
    code; the submitter's own files are not on this machine). The needs of an instance built
    with the options where it builds here (a policy's needs may follow its options or
    checkpoint: replay's ``shift``, LeRobot's inputs), else its class's; None for a policy
    that cannot be looked up here."""
    from occbench.policies import registry

    registered = dict(registry.entry_points())
    registered.update({ep.value: ep for ep in list(registered.values())})
    if name in registered:
        name = registered[name].name
    elif ":" not in name:
        return None
    try:
        cls = registry.find(name)
    except registry.PolicyError:  # not installed here, or broken: nothing to compare with
        return None
    try:
        policy, _ = registry.build(name, {str(k): str(v) for k, v in options.items()})
        return policy.needs
    except Exception:  # noqa: BLE001  (a checkpoint not here, options it refuses)
        return getattr(cls, "needs", None)


def check_policy(run_dir: Path, manifest: dict[str, Any]) -> None:
    """Refuse a run marked unprivileged whose inputs, or registered policy, read the simulator."""
    policy = manifest["policy"]
    inputs = policy.get("inputs") if isinstance(policy.get("inputs"), dict) else {}
    options = policy.get("options") if isinstance(policy.get("options"), dict) else {}
    name = policy.get("name")
    if policy.get("privileged") is True:
        return
    if inputs.get("privileged") or inputs.get("sim_state"):
        raise SubmissionError(
            f"{run_dir}: the manifest's policy inputs read the simulator's state, "
            "but it says privileged false"
        )
    if not isinstance(name, str):
        return
    needs = registered_needs(name, options)
    if needs is not None and (getattr(needs, "privileged", False) or
                              getattr(needs, "sim_state", False)):  # fmt: skip
        with_options = f" with options {options}" if options else ""
        raise SubmissionError(
            f"{run_dir}: policy {name!r}{with_options} is registered as reading the "
            "simulator's state (needs privileged), but the run's manifest says privileged false"
        )


def check_isolation(run_dir: Path, manifest: dict[str, Any]) -> None:
    """Refuse a vision run whose policy ran in the env's process, where it could change the env.

    Only a privileged policy (it reads the live simulation, which cannot cross a process
    boundary) may run there, and its row goes to the privileged table.
    """
    policy = manifest["policy"]
    if policy.get("privileged") is True or policy.get("isolation") == "process":
        return
    raise SubmissionError(
        f"{run_dir}: the policy ran in the env's process (isolation "
        f"{policy.get('isolation', 'not recorded')}), where it can change what it is scored "
        "on; the vision table takes runs whose policy ran in its own process: re-score with "
        "--isolation auto (the default) or process"
    )


def check_records(
    run_dir: Path, records: list[EpisodeRecord], settings: dict[str, Any], tasks: list[str]
) -> None:
    """Refuse records that the run's settings and the tasks' goals could not have produced."""
    episodes, seed, max_steps = settings["episodes"], settings["seed"], settings["max_steps"]
    atoms = {t: set(goal_atoms(t)) for t in tasks}
    n_init = {t: catalog.task_info(t).init_states for t in tasks}
    seen: set[tuple[str, int]] = set()
    for r in records:
        where = f"{run_dir}: {EPISODES_FILE}: {r.task} episode {r.episode}"
        if r.task not in atoms:
            raise SubmissionError(f"{where}: a record of a task the run does not cover")
        if not 0 <= r.episode < episodes:
            raise SubmissionError(f"{where}: the run has episodes 0 to {episodes - 1}")
        if (r.task, r.episode) in seen:
            raise SubmissionError(f"{where} is recorded twice; a run records each episode once")
        seen.add((r.task, r.episode))
        want = (protocol.init_index(r.episode, n_init[r.task]),
                protocol.episode_seed(seed, r.episode))  # fmt: skip
        if (r.init_index, r.seed) != want:
            raise SubmissionError(
                f"{where} started from init state {r.init_index} with seed {r.seed}; "
                f"the protocol's are {want[0]} and {want[1]}"
            )
        limit = max_steps[r.task]
        if r.steps > limit:
            raise SubmissionError(
                f"{where} took {r.steps} steps, more than the run's max_steps {limit}"
            )
        if r.error is not None:
            if r.success:
                raise SubmissionError(f"{where} is a success that ended in an error")
            continue
        if set(r.subgoals) != atoms[r.task]:
            raise SubmissionError(
                f"{where} records the goal atoms {sorted(r.subgoals)}, the task's are "
                f"{sorted(atoms[r.task])}"
            )
        if r.success != all(r.subgoals.values()):
            false = sorted(k for k, v in r.subgoals.items() if not v)
            raise SubmissionError(
                f"{where} says success {str(r.success).lower()} while its goal atoms say "
                + (f"{false} are false" if false else "every atom holds")
            )
        if not r.success and r.steps != limit:
            raise SubmissionError(
                f"{where} failed without an error after {r.steps} steps; a failure runs to "
                f"the run's max_steps {limit}"
            )
