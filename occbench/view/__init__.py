"""3D pages of occbench's scenes in a browser (viser): tasks, datasets and live teleoperation."""
