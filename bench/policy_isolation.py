"""What running the policy in its own process costs per step, against running it in the env's.

    .venv/bin/python bench/policy_isolation.py [--task scene2_bowl] [--steps 10] [--rounds 60]

One env (agent view and wrist at 128 px, the default ``Needs``) steps with the same
trivial policy (``fake_policies``-like: it returns a fixed action after reading both
images) called two ways, interleaved in rounds: in this process, and through
``occbench.eval.isolation.PolicyProcess`` (its own process; observations and actions
cross a socket pair in ``wire`` messages). It times blocks of ``steps`` full steps (act +
env.step, one episode running on), alternating the two ways block by block; the result
is the median per-block overhead (isolated - in-process) / in-process, the goal < 5% of
a step. The round trip alone (encode, send, the other process's answer, decode) is also
given, in microseconds and as a fraction of the in-process step: on a loaded machine
the block ratios swing with the load, the round trip much less.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

import occbench  # noqa: F401  (GL backend before mujoco)
from occbench.policies.base import Needs

ACTION = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])


class ReadsTwoCameras:
    """The cheapest honest policy: touches both images, returns a fixed action."""

    needs = Needs(cameras=("agentview", "wrist"), image_size=128)

    def reset(self, task: object) -> None:
        pass

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        _ = int(observation["agentview"][0, 0, 0]) + int(observation["wrist"][0, 0, 0])
        return ACTION


def _steps(env, policy, obs, steps: int) -> tuple[float, dict]:
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, *_ = env.step(np.asarray(policy.act(obs)))
    return time.perf_counter() - t0, obs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="scene2_bowl")
    parser.add_argument("--steps", type=int, default=10, help="steps per block")
    parser.add_argument("--rounds", type=int, default=60, help="blocks each way")
    args = parser.parse_args()

    from occbench.env import OccEnv
    from occbench.eval.isolation import PolicyProcess

    needs = ReadsTwoCameras.needs
    env = OccEnv(args.task, cameras=needs.cameras, image_size=needs.image_size)
    obs, _ = env.reset(seed=0)
    here = ReadsTwoCameras()
    there = PolicyProcess("policy_isolation:ReadsTwoCameras", {})  # bench/ is on sys.path
    try:
        _steps(env, there, obs, 10)  # warm both paths
        _steps(env, here, obs, 10)
        ratios, per_step = [], {"in_process_ms": [], "isolated_ms": []}
        obs, _ = env.reset(seed=0)
        for r in range(args.rounds):
            order = [("in_process_ms", here), ("isolated_ms", there)]
            if r % 2:
                order.reverse()
            took = {}
            for name, policy in order:
                took[name], obs = _steps(env, policy, obs, args.steps)
                per_step[name].append(1e3 * took[name] / args.steps)
            ratios.append(took["isolated_ms"] / took["in_process_ms"] - 1.0)
        trips = []
        for _ in range(200):
            t0 = time.perf_counter()
            there.act(obs)
            trips.append(time.perf_counter() - t0)
    finally:
        there.close()
        env.close()
    print(json.dumps({
        "task": args.task,
        "cameras": list(needs.cameras),
        "image_size": needs.image_size,
        "steps_per_round": args.steps,
        "rounds": args.rounds,
        "in_process_ms_per_step": round(statistics.median(per_step["in_process_ms"]), 3),
        "isolated_ms_per_step": round(statistics.median(per_step["isolated_ms"]), 3),
        "overhead_per_step": round(statistics.median(ratios), 4),
        "round_trip_us_median": round(1e6 * statistics.median(trips), 1),
        "round_trip_per_step": round(
            statistics.median(trips) / (1e-3 * statistics.median(per_step["in_process_ms"])), 4
        ),
        "goal": "overhead_per_step < 0.05",
    }, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
