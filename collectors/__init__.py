"""Input devices for occbench collect (issue 5)."""
