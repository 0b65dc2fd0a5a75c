"""The suite's own checks: task files checked, init states made, occlusion certified."""
