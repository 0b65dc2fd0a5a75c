"""Plug-in policies for occbench score (issue 4)."""
