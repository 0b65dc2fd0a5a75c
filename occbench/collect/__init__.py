"""occbench collect: teleoperated demonstrations into LeRobot datasets that replay exactly.

    device --> recorder (episode loop, 20 Hz) --> dataset (``occbench.dataset``)
                 |--> live view (viser page, OpenCV window or a status line)
                 '--> raw log (MCAP, Foxglove schemas)

``collect()`` (``session``) runs a whole session; ``verify_episode()`` (``replay``)
restores every recorded state and checks the recorded images and success flags.
"""

from occbench.collect.errors import CollectError
from occbench.collect.session import CollectConfig, CollectSummary, collect, scripted_demos

__all__ = [
    "CollectConfig",
    "CollectError",
    "CollectSummary",
    "collect",
    "scripted_demos",
]
