"""Import occbench before anything imports mujoco: it picks the headless GL backend."""

import occbench  # noqa: F401
