"""Imports run one way: the package's modules form no import cycle (counting the imports inside
functions too), the package never imports the scripts of ``postprocess/`` nor edits ``sys.path``,
and no module imports another module's private name. The checker is shown to find a cycle when
one is added to a copy of the package."""
from __future__ import annotations

import ast
import shutil
from pathlib import Path

import pytest

pytestmark = pytest.mark.serial

PACKAGE = Path(__file__).resolve().parent.parent / "isph_mpi"


def _module_name(path, root):
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def import_graph(root):
    """{module: {(imported module, names, line)}} over every ``import`` statement of the package
    at ``root``, at any depth of the code (module level or inside a function)."""
    modules = {_module_name(p, root): p for p in root.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                for a in node.names:
                    edges.add((a.name, (), node.lineno))
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[:len(base) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module
                for a in node.names:  # "from pkg import submodule" imports the submodule
                    sub = f"{target}.{a.name}"
                    if sub in modules:
                        edges.add((sub, (), node.lineno))
                    else:
                        edges.add((target, (a.name,), node.lineno))
        graph[name] = {e for e in edges if e[0] in modules}
        graph[name].add(("__external__", tuple(sorted(e[0] for e in edges if e[0] not in modules)), 0))
    return graph


def find_cycle(graph):
    """One import cycle of ``graph`` as a list of modules (first == last), or None."""
    succ = {m: sorted({t for t, _, _ in e if t in graph and t != m}) for m, e in graph.items()}
    state, stack = {}, []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in succ[m]:
            if state.get(t) == 1:
                return stack[stack.index(t):] + [t]
            if t not in state:
                found = visit(t)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_the_package_has_no_import_cycle():
    cycle = find_cycle(import_graph(PACKAGE))
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_checker_finds_an_added_cycle(tmp_path):
    copy = tmp_path / "isph_mpi"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    kernels = copy / "physics" / "kernels.py"
    kernels.write_text(kernels.read_text() + "\n\ndef _late():\n    from ..simulation import solver  # noqa\n")
    cycle = find_cycle(import_graph(copy))
    assert cycle is not None and "isph_mpi.physics.kernels" in cycle and "isph_mpi.simulation.solver" in cycle


def test_the_package_imports_no_script_no_private_name_and_leaves_sys_path():
    graph = import_graph(PACKAGE)
    for module, edges in graph.items():
        external = next(names for t, names, _ in edges if t == "__external__")
        assert not any(e.split(".")[0] in {"common", "postprocess"} for e in external), module
        for target, names, line in edges:
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            assert target == "__external__" or not private, f"{module}:{line} imports {private} from {target}"
    for path in PACKAGE.rglob("*.py"):
        assert "sys.path" not in path.read_text(), f"{path} edits sys.path"
