"""3D pages of occbench's scenes in a browser (viser): tasks, datasets and live teleoperation."""

HOST = "127.0.0.1"
"""Address the pages are served on unless told: this machine only (an SSH tunnel reaches it)."""
PORT = 8080
"""Port the pages are served on unless told (the next free one when it is taken)."""
