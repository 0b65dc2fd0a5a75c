"""Walk a LIBERO-dialect checkout's .bddl files: check, build, reset, load its init states, step.

One line per file: ``ok`` with the init-state count, or the stage that failed and why.
The checkout is read where it is (``OCCBENCH_LIBERO_OCC`` or the first argument): a
folder holding ``bddl_files/<suite>/*.bddl`` and ``init_files/<suite>/*.pruned_init``
(LIBERO-Occ's ``benchmark_assets``, or the checkout above it).

    nice -n 19 python tools/libero_occ_check.py /path/to/Libero-Occ [--steps 10] [--init 3]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

STEPS = 10


def _init_states(env, path: Path, suite: object):
    """The suite's init states, or (a suite that does not know the file) the sibling file's."""
    from occbench.libero.init_file import load_init_states
    from occbench.libero.state_map import StateMap
    from occbench.libero.suite import LiberoSuite

    if isinstance(suite, LiberoSuite):
        return env.load_init_states()
    init = path.parents[2] / "init_files" / path.parent.name / f"{path.stem}.pruned_init"
    smap = StateMap.build(env.problem, env.model)
    if smap.unmapped:
        raise ValueError(f"joints the states do not cover: {smap.unmapped}")
    return smap.apply(load_init_states(init), env.get_state(), origin=str(init))


def check_file(path: Path, steps: int, inits: int) -> str:
    """``ok ...`` or ``FAIL <stage>: <reason>`` for one file."""
    from occbench import catalog, protocol
    from occbench.env import OccEnv
    from occbench.errors import OccbenchError
    from occbench.suite.check import check

    t0 = time.perf_counter()
    report = check(str(path))
    if not report.ok:
        return f"FAIL check: {report.errors[0]}"
    stage = "find"
    try:
        found = catalog.find_task(path)
        suite, task_id = found if found is not None else (None, None)
        provider = getattr(suite, "provider", None) or "libero"
        stage = "build"
        env = OccEnv(path, cameras=(), provider=provider)
        try:
            stage = "reset"
            env.reset(seed=0)
            stage = "init states"
            states = env.init_states = _init_states(env, path, suite)
            for i in range(min(inits, len(states))):
                env.reset(seed=i, options={"init_state": i})
                stage = f"step (init state {i})"
                for _ in range(steps):
                    env.step(protocol.WARMUP_ACTION)
                stage = "init states"
        finally:
            env.close()
    except (OccbenchError, Exception) as exc:  # one line per file, whatever it raised
        msg = str(exc).splitlines()[0] if str(exc) else ""
        return f"FAIL {stage}: {type(exc).__name__}: {msg}"
    took = time.perf_counter() - t0
    n = len(states)
    return f"ok   {provider}, {n} init states, {inits} restored x {steps} steps ({took:.0f} s)"


def main(argv: list[str] | None = None) -> int:
    """Check every file under the root; exit 1 if any fails."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("root", nargs="?", default=os.environ.get("OCCBENCH_LIBERO_OCC"))
    p.add_argument("--steps", type=int, default=STEPS)
    p.add_argument("--init", type=int, default=1, help="init states restored and stepped per file")
    p.add_argument("--only", default="", help="regular expression the files' paths match")
    args = p.parse_args(argv)
    if not args.root:
        p.error("name the checkout (argument or OCCBENCH_LIBERO_OCC)")
    from occbench.libero.dialect import layout_files

    files = layout_files(args.root, args.only)
    if not files:
        print(f"error: {args.root}: no bddl_files/<suite>/*.bddl", file=sys.stderr)
        return 2
    bad = 0
    for f in files:
        line = check_file(f, args.steps, args.init)
        bad += line.startswith("FAIL")
        print(f"{f.parent.name}/{f.stem}: {line}", flush=True)
    print(f"{len(files) - bad}/{len(files)} files build, reset, restore and step")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
