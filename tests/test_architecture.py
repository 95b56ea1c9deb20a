"""The layers of the package (docs/architecture.md), read off the source's import statements.

Every ``import`` and ``from … import`` of our own code counts, at module level or inside a function
(a lazy import is still a dependency). A ``from package import name`` that names a submodule is an
edge to that submodule, otherwise to the package's ``__init__``.
"""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
OURS = ("diffprocam", "runtime")

# What each layer may import besides itself (``None``: anything of ours but what is listed in FORBIDDEN).
ALLOWED = {
    "diffprocam.models": set(),
    "diffprocam.fit": {"diffprocam.models"},
    "diffprocam.render": {"diffprocam.models"},
    "diffprocam.structured_light": {"diffprocam.models"},
    "diffprocam.sim": {"diffprocam.models", "diffprocam.boards"},
    "diffprocam.boards": {"diffprocam.models"},
    "diffprocam.io": {"diffprocam.models", "diffprocam.structured_light"},
    "diffprocam.perceive": {"diffprocam.models", "diffprocam.fit", "diffprocam.structured_light"},
    "diffprocam.control": {"diffprocam.models"},
}
EVERYWHERE = {"diffprocam._lazy"}
"""What every layer may import: the packages' lazy-export helper (standard library only)."""
FORBIDDEN = {
    "diffprocam.pipelines": {"diffprocam.cli", "runtime"},
    "runtime": {"diffprocam.cli"},
}


def _module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, pathlib.Path]:
    found = {}
    for top in OURS:
        for path in sorted((ROOT / top).rglob("*.py")):
            found[_module_name(path)] = path
    return found


MODULES = _modules()


def _imports(name: str, path: pathlib.Path) -> set[str]:
    """Our modules that ``name`` imports."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            targets = [
                f"{module}.{alias.name}" if f"{module}.{alias.name}" in MODULES else module
                for alias in node.names
            ]
        else:
            continue
        for target in targets:
            while target and target not in MODULES:
                target = target.rpartition(".")[0]
            if target and target.split(".")[0] in OURS and target != name:
                out.add(target)
    return out


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _layer(name: str) -> str:
    for layer in sorted({**ALLOWED, **FORBIDDEN}, key=len, reverse=True):
        if name == layer or name.startswith(layer + "."):
            return layer
    return name


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_layer_imports_only_what_it_may(layer):
    wrong = sorted(
        f"{name} imports {target}"
        for name, targets in GRAPH.items()
        if _layer(name) == layer
        for target in targets
        if _layer(target) != layer and _layer(target) not in ALLOWED[layer] | EVERYWHERE
    )
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_layer_avoids_what_is_above_it(layer):
    wrong = sorted(
        f"{name} imports {target}"
        for name, targets in GRAPH.items()
        if _layer(name) == layer
        for target in targets
        if _layer(target) in FORBIDDEN[layer] or any(target.startswith(f + ".") for f in FORBIDDEN[layer])
    )
    assert not wrong, "\n".join(wrong)


def test_no_import_cycles():
    """No module reaches itself through imports (Tarjan's strongly connected components)."""
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert not cycles, "\n".join(" <-> ".join(c) for c in cycles)


def test_no_sys_path_edits_outside_tests():
    """Scripts import the package and its helpers as installed (``python -m``), not by editing sys.path.
    The one exception is the ROS bridge, which adds Debian's ROS packages after the environment's own."""
    offenders = []
    for top in ("diffprocam", "runtime", "bench", "experiments"):
        for path in sorted((ROOT / top).rglob("*.py")):
            if path.relative_to(ROOT).as_posix() == "runtime/ros.py":
                continue
            for number, line in enumerate(path.read_text().splitlines(), start=1):
                if "sys.path." in line and not line.lstrip().startswith("#"):
                    offenders.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not offenders, "\n".join(offenders)


def test_the_graph_is_not_empty():
    """Guards the tests above against reading nothing (a moved root, a parse that finds no imports)."""
    assert len(MODULES) > 50
    assert "diffprocam.models" in GRAPH["diffprocam.fit._procam"]
