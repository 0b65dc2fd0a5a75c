"""occbench: occlusion-focused manipulation benchmark on LIBERO's BDDL dialect and robosuite 1.5."""

from occbench import tether

tether.tie()  # first: a worker dies with its run even if the run is killed during its imports

from pathlib import Path  # noqa: E402

from occbench import _checkout, _gl, _logging  # noqa: E402

_checkout.install(Path(__file__).parent)  # a checkout's own policies/, collectors/, tasks/
_gl.configure()
_logging.quiet_robosuite()

__version__ = "0.1.0"


def _register() -> None:
    """``gymnasium.make("occbench/<task_id>-v0")`` for every shipped task (no env is built).

    Episodes are truncated at the task's max steps (its suite's ``max_steps``).
    """
    import gymnasium

    from occbench import catalog

    for task_id in catalog.task_files():
        env_id = catalog.gym_id(task_id)
        if env_id not in gymnasium.registry:
            gymnasium.register(
                env_id,
                entry_point="occbench.env:OccEnv",
                kwargs={"task": task_id},
                max_episode_steps=catalog.max_steps(task_id),
            )


_register()


def make(task, **options):  # type: ignore[no-untyped-def]
    """An occbench env for a task id or ``.bddl`` path; see ``occbench.env.OccEnv``."""
    from occbench.env import make as _make

    return _make(task, **options)
