"""Workers tied to their parent from their first import of occbench (issue 28, point 2)."""

import os
import signal
import subprocess
import sys
import textwrap

from processes import alive, still_alive

from occbench.tether import EXIT_ORPHAN, PARENT_ENV

ENV = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))


def test_a_worker_whose_parent_died_before_it_could_tie_itself_exits_at_import():
    # its parent is this process, not pid 1: as if the run that started it had died
    done = subprocess.run([sys.executable, "-c", "import occbench; print('went on')"],
                          env={**ENV, PARENT_ENV: "1"}, capture_output=True, text=True)  # fmt: skip
    assert (done.returncode, done.stdout) == (EXIT_ORPHAN, "")


def test_a_process_started_without_the_variable_is_not_tied():
    done = subprocess.run([sys.executable, "-c", "import occbench; print('went on')"],
                          env=ENV, capture_output=True, text=True)  # fmt: skip
    assert (done.returncode, done.stdout) == (0, "went on\n")


WORKER = """
import os, signal, time
import occbench
print(os.getpid(), signal.getsignal(signal.SIGINT) is signal.SIG_IGN,
      os.environ.get("OCCBENCH_PARENT"), flush=True)
time.sleep(120)
"""

RUN = f"""
import subprocess, sys, time
from occbench.tether import starting_workers
with starting_workers():
    subprocess.Popen([sys.executable, "-c", {WORKER!r}])
time.sleep(120)
"""


def test_a_tied_worker_ignores_ctrl_c_and_dies_with_its_parent_killed_9():
    run = subprocess.Popen([sys.executable, "-c", textwrap.dedent(RUN)], env=ENV,
                           stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        pid, ignores_ctrl_c, passed_on = run.stdout.readline().split()
        worker = int(pid)
        assert alive(worker) and ignores_ctrl_c == "True"
        assert passed_on == "None"  # its own children are tied to it, not to the run
        os.kill(worker, signal.SIGINT)
        assert still_alive({worker}, 0.5) == [worker]
    finally:
        run.kill()
        run.wait()
    assert still_alive({worker}, 2.0) == []
