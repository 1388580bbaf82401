"""The import graph of hapjax/: no cycles, counting the imports inside functions too.

A cycle through a function-level import runs today and breaks the day someone moves an import
to the top of a file; it also says that two modules are one idea split in two. The graph is read
from the source (ast), so the test imports nothing of hapjax. The last test runs one fresh process:
what a warm start imports (every module it loads is paid on every run).
"""

from __future__ import annotations

import ast
import os
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
ROOT = REPO / "hapjax"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def import_graph() -> dict[str, set[str]]:
    """hapjax module -> the hapjax modules it imports (anywhere in the file)."""
    files = {_module_name(p): p for p in ROOT.rglob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in files}
    for mod, path in files.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:                       # relative import
                    pkg = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    pkg = pkg[: len(pkg) - (node.level - 1)]
                    base = ".".join(pkg + ([base] if base else []))
                # `from pkg import sub` imports the module pkg.sub when there is one
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in files else base for a in node.names]
            for t in targets:
                while t and t not in files:          # `import hapjax.x.y` names a module or its package
                    t = t.rpartition(".")[0]
                if t and t != mod and t.startswith("hapjax"):
                    graph[mod].add(t)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_graph_is_read():
    g = import_graph()
    assert "hapjax.model.readings" in g["hapjax.model.policies"]
    assert "hapjax.model.params" in g["hapjax.model.readings"]
    assert "hapjax.studies.sweep.design" in g["hapjax.studies.sweep.spec"]


def test_cycles_are_found():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_in_hapjax():
    found = cycles(import_graph())
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_a_run_imports_no_heavy_scipy_modules():
    """Building a scenario, its statistics and its explore figures import no scipy.stats,
    scipy.special or scipy.ndimage (0.7, 0.2–0.35 and 0.3 s of a warm start;
    `hapjax.model.distance` and `intervals.t_quantile`'s table stand in), nor pyplot."""
    import subprocess
    import sys

    code = ("import sys, hapjax; from hapjax.studies import intervals; import hapjax.io.plots.explore; "
            "hapjax.load_scenario('II'); intervals.t_quantile(8); "
            "bad = [m for m in ('scipy.stats', 'scipy.special', 'scipy.ndimage', 'matplotlib.pyplot') if m in sys.modules]; "
            "assert not bad, bad")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO,
                       env=dict(os.environ, JAX_PLATFORMS="cpu"))
    assert r.returncode == 0, r.stderr
