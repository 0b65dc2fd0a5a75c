"""Read access to a running simulation, handed to privileged policies (experts)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from occbench.scene.index import SceneIndex


@dataclass(frozen=True)
class SceneView:
    """Live model and data of one env with its name index; readers must not write to it."""

    index: SceneIndex
    model: mujoco.MjModel
    data: mujoco.MjData
    eef_site: int

    def position(self, name: str) -> np.ndarray:
        """World position of an instance's root body (its bottom centre)."""
        return self.data.xpos[self.index.instance(name).root_body].copy()

    def rotation(self, name: str) -> np.ndarray:
        """World rotation matrix of an instance's root body."""
        return self.data.xmat[self.index.instance(name).root_body].reshape(3, 3).copy()

    def site(self, key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A region site's world position, rotation and half-sizes."""
        s = self.index.sites[key].site_id
        return (
            self.data.site_xpos[s].copy(),
            self.data.site_xmat[s].reshape(3, 3).copy(),
            self.model.site_size[s].copy(),
        )

    def geom(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A geom's world position, rotation and size, by full name."""
        g = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, name)
        if g < 0:
            raise KeyError(f"no geom named {name!r}")
        return (
            self.data.geom_xpos[g].copy(),
            self.data.geom_xmat[g].reshape(3, 3).copy(),
            self.model.geom_size[g].copy(),
        )

    def joint(self, name: str, kind: str) -> float:
        """Value of the (first) articulation joint of ``kind`` on an instance or site key."""
        j = self.index.joints_of(name, kind)[0]
        return float(self.data.qpos[j.qpos])

    @property
    def eef_pos(self) -> np.ndarray:
        """The gripper's grip-site position."""
        return self.data.site_xpos[self.eef_site].copy()

    @property
    def eef_rot(self) -> np.ndarray:
        """The gripper's grip-site rotation (local z points out of the fingers)."""
        return self.data.site_xmat[self.eef_site].reshape(3, 3).copy()
