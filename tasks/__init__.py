"""occbench's shipped task suites: one folder per suite, one .bddl file per task."""
