"""A policy for the benchmarks: the scripted expert, but asking for two 128x128 cameras."""

from occbench.policies.base import Needs
from occbench.policies.scripted import ScriptedPolicy


class ScriptedWithCameras(ScriptedPolicy):
    """The expert's actions, with agentview and wrist rendered every step (as a VLA would need)."""

    needs = Needs(cameras=("agentview", "wrist"), image_size=128, privileged=True)
