"""occbench collect: teleoperated demonstrations into LeRobot datasets that replay exactly.

    device --> recorder (episode loop, 20 Hz) --> dataset (LeRobot v3.0 + occbench sidecar)
                 |--> live view (viser page, OpenCV window or a status line)
                 '--> raw log (MCAP, Foxglove schemas)

``collect()`` (``session``) runs a whole session; ``verify_episode()`` (``replay``)
restores every recorded state and checks the recorded images and success flags.
"""

from occbench.collect.errors import CollectError, DatasetRefused
from occbench.collect.session import CollectConfig, CollectSummary, collect, scripted_demos

__all__ = [
    "CollectConfig",
    "CollectError",
    "CollectSummary",
    "DatasetRefused",
    "collect",
    "scripted_demos",
]
