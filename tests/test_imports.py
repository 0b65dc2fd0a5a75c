"""No two of occbench's top-level packages import each other, in either direction.

Every module under ``occbench/``, ``policies/`` (installed as ``occbench.policies``) and
``collectors/`` (``occbench.collectors``) is parsed with ``ast``, never imported; every
import counts, also those inside functions, except those under ``if TYPE_CHECKING:``
(annotations only, never run). Each import is mapped to the top-level package or module
it lands in (``occbench.X``); a pair that imports each other is a circle of concepts:
the data flows one way (task file -> problem -> scene -> env -> runner -> records ->
scores; device -> recorder -> dataset -> replay).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FOLDERS = {"occbench": "occbench", "policies": "occbench.policies",
           "collectors": "occbench.collectors"}  # fmt: skip


def _top(module: str) -> str | None:
    """``occbench.X`` of a module under occbench (None: outside, or the root package)."""
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == "occbench" and len(parts) > 1 else None


def _typing_only(tree: ast.AST) -> set[int]:
    """The ids of the nodes under ``if TYPE_CHECKING:`` blocks."""
    return {
        id(n)
        for block in ast.walk(tree)
        if isinstance(block, ast.If) and "TYPE_CHECKING" in ast.unparse(block.test)
        for stmt in block.body
        for n in ast.walk(stmt)
    }


def _imported(node: ast.AST, package: str) -> list[str]:
    """The modules an import statement names (absolute; ``from occbench import x``: x's)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if not isinstance(node, ast.ImportFrom):
        return []
    base = node.module or ""
    if node.level:
        parts = package.split(".")
        base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
    if base == "occbench":
        return [f"occbench.{alias.name}" for alias in node.names]
    return [base]


def import_edges(root: Path) -> dict[tuple[str, str], list[str]]:
    """(importer, imported) top-level package -> the ``file:line`` of each such import."""
    edges: dict[tuple[str, str], list[str]] = {}
    for folder, name in FOLDERS.items():
        for path in sorted((root / folder).rglob("*.py")):
            parts = list(path.relative_to(root / folder).with_suffix("").parts)
            is_init = parts[-1] == "__init__"
            module = ".".join([name, *(parts[:-1] if is_init else parts)])
            package = module if is_init else module.rpartition(".")[0]
            source = _top(module)
            tree = ast.parse(path.read_text(), filename=str(path))
            skip = _typing_only(tree)
            for node in ast.walk(tree):
                if id(node) in skip:
                    continue
                for target in map(_top, _imported(node, package)):
                    if source and target and target != source:
                        where = f"{path.relative_to(root)}:{node.lineno}"
                        edges.setdefault((source, target), []).append(where)
    return edges


def mutual_pairs(root: Path) -> list[str]:
    """Each pair of top-level packages that import each other, with where, one line each."""
    edges = import_edges(root)
    return [
        f"{a} <-> {b} ({', '.join(there)} | {', '.join(edges[(b, a)])})"
        for (a, b), there in sorted(edges.items())
        if a < b and (b, a) in edges
    ]


def test_the_edges_see_imports_inside_functions_and_relative_ones():
    edges = import_edges(ROOT)
    # occbench/collect/live.py imports the view's scene drawing inside a method
    live = edges[("occbench.collect", "occbench.view")]
    assert any(w.startswith("occbench/collect/live.py:") for w in live)
    # policies/ counts as occbench.policies; the suite runs its scripted expert
    assert ("occbench.suite", "occbench.policies") in edges
    assert ("occbench.policies", "occbench.best_view") in edges


def test_no_two_packages_import_each_other():
    pairs = mutual_pairs(ROOT)
    assert not pairs, "packages that import each other:\n" + "\n".join(pairs)


# -- a checkout imports its own plug-in folders ---------------------------------------------

WHERE = (
    "import json, occbench, occbench.collectors, occbench.policies, occbench.tasks\n"
    "import occbench.policies.scripted\n"
    "from occbench import catalog\n"
    "m = (occbench, occbench.collectors, occbench.policies, occbench.tasks,\n"
    "     occbench.policies.scripted)\n"
    "print(json.dumps([x.__file__ for x in m] + [str(catalog.task_root())]))\n"
)


def _imported_from(pythonpath: Path, cwd: Path) -> list[Path]:
    """Where a fresh python with ``PYTHONPATH=pythonpath`` (nothing else on it) imports
    occbench, its three plug-in packages and a policy from, and the folder the catalog
    reads the shipped suites from."""
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": str(pythonpath)}
    done = subprocess.run([sys.executable, "-c", WHERE], env=env, cwd=cwd, capture_output=True,
                          text=True, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr
    return [Path(p) for p in json.loads(done.stdout.splitlines()[-1])]


def _copy(src: Path, dst: Path) -> None:
    import shutil

    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__", "*.npz"))


def test_a_copy_of_the_tree_on_pythonpath_imports_its_own_plugin_folders(tmp_path):
    """With an editable install (this venv's), ``PYTHONPATH=<copy>`` imports everything
    from the copy: not occbench from the copy and policies/collectors/tasks from the
    installed checkout (pyproject's package-dir), which made mutation testing and any
    second checkout silently test the installed code."""
    from occbench import _checkout

    copy = tmp_path / "tree"
    for folder in ("occbench", *_checkout.FOLDERS.values()):
        _copy(ROOT / folder, copy / folder)
    files = _imported_from(copy, tmp_path)
    assert all(f.is_relative_to(copy) for f in files), files
    assert files[2] == copy / "policies" / "__init__.py" and files[-1] == copy / "tasks"


def test_a_wheels_layout_imports_the_plugin_folders_under_occbench(tmp_path):
    """A wheel puts them at ``occbench/policies`` and so on; top-level ``policies/`` etc. of
    other distributions beside it are not occbench's."""
    from occbench import _checkout

    site = tmp_path / "site"
    _copy(ROOT / "occbench", site / "occbench")
    for name, folder in _checkout.FOLDERS.items():
        _copy(ROOT / folder, site / "occbench" / name.rpartition(".")[2])
        (site / folder).mkdir()
        (site / folder / "__init__.py").write_text("raise ImportError('not occbench')\n")
    files = _imported_from(site, tmp_path)
    assert all(f.is_relative_to(site / "occbench") for f in files), files
    assert files[2] == site / "occbench" / "policies" / "__init__.py"


def test_the_plugin_folders_are_pyprojects_package_dir():
    import tomllib

    from occbench import _checkout

    with open(ROOT / "pyproject.toml", "rb") as f:
        package_dir = tomllib.load(f)["tool"]["setuptools"]["package-dir"]
    assert package_dir == {"occbench": "occbench", **_checkout.FOLDERS}
