"""occbench in ``lerobot-eval``: importing this registers ``--env.type=occbench``.

LeRobot imports every installed distribution named ``lerobot_env_*`` before it parses
its command line (``register_third_party_plugins``), so installing this distribution is
all it takes: ``lerobot-eval --policy.path=CKPT --env.type=occbench --env.task=occlusion``.
"""

import occbench  # noqa: F401  (the headless GL backend, before anything imports mujoco)

from .config import OccbenchEnv
from .env import ProtocolEnv

__all__ = ["OccbenchEnv", "ProtocolEnv"]
