"""The scripted expert solves every task from a few init states within max steps."""

import pytest

from occbench import catalog
from occbench.env import OccEnv
from occbench.eval.episode import rollout
from occbench.policies.scripted import NoPlanError, ScriptedPolicy
from occbench.protocol import EpisodeContext

TASKS = sorted(catalog.task_files("occlusion-lite"))


@pytest.mark.parametrize("task", TASKS)
def test_expert_solves_init_states(task):
    info = catalog.task_info(task)
    env = OccEnv(task, cameras=())
    policy = ScriptedPolicy()
    results = [rollout(env, policy, task, max_steps=info.max_steps, init_state=i) for i in (0, 1)]
    env.close()
    for r in results:
        assert r.success, (r.subgoals, r.error)
        assert r.steps <= info.max_steps


def test_expert_is_deterministic():
    env = OccEnv("scene2_bowl", cameras=())
    policy = ScriptedPolicy()
    a = rollout(env, policy, "scene2_bowl", max_steps=300, init_state=3)
    b = rollout(env, policy, "scene2_bowl", max_steps=300, init_state=3)
    env.close()
    assert (a.success, a.steps) == (b.success, b.steps)


def test_no_plan_is_a_clear_error():
    env = OccEnv("tests/data/bddl/predicates_scene.bddl", cameras=())
    env.reset(seed=0)
    with pytest.raises(NoPlanError, match="no plan for 'predicates_scene'.*scene2_bowl"):
        ScriptedPolicy().reset(EpisodeContext("predicates_scene", env.problem, env.scene_view()))
    env.close()
