"""The package reads like the pipeline, and lower layers never import higher ones: a flow
method must stay usable without the gesture stack, a recogniser without ROS."""

from __future__ import annotations

import ast
from pathlib import Path

import miburi

ORDER = ["utils", "ros", "flow", "gesture", "live", "robot", "perf", "cli"]  # each may import only those before it


def _imports(path: Path) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append(node.module)
    return out


def test_lower_layers_never_import_higher_ones():
    root = Path(miburi.__file__).parent
    bad = []
    for f in sorted(root.rglob("*.py")):
        layer = f.relative_to(root).parts[0]
        if layer not in ORDER:
            continue
        for mod in _imports(f):
            parts = mod.split(".")
            if parts[0] == "miburi" and len(parts) > 1 and parts[1] in ORDER and ORDER.index(parts[1]) > ORDER.index(layer):
                bad.append(f"{f.relative_to(root)} imports {mod}")
    assert not bad, "\n".join(bad)


def test_every_package_has_a_layer():
    root = Path(miburi.__file__).parent
    packages = sorted(p.name for p in root.iterdir() if (p / "__init__.py").is_file())
    assert packages and set(packages) <= set(ORDER), f"packages without a layer: {set(packages) - set(ORDER)}"


def _module_graph(root: Path) -> dict[str, set[str]]:
    """module -> the miburi modules it imports (at any depth of the file: lazy imports count)."""
    def resolve(name: str) -> str | None:
        parts = name.split(".")
        while parts:
            p = root.parent.joinpath(*parts)
            if p.with_suffix(".py").is_file() or (p / "__init__.py").is_file():
                return ".".join(parts)
            parts = parts[:-1]
        return None

    graph: dict[str, set[str]] = {}
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(root.parent).with_suffix("")
        mod = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        package = mod if rel.name == "__init__" else mod.rpartition(".")[0]
        out = set()
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                names = [f"{base}.{a.name}" for a in node.names]
            for n in names:
                target = resolve(n) if n.startswith("miburi") else None
                if target and target != mod and not mod.startswith(target + ".") :
                    out.add(target)
        graph[mod] = out
    return graph


def test_no_import_cycles_between_modules():
    """A factory importing the modules that import it back (sources <-> src_*) hides which one is
    the base; shared types live in a module of their own."""
    graph = _module_graph(Path(miburi.__file__).parent)
    cycles, state = [], {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for n in sorted(graph.get(m, ())):
            if n not in graph:
                continue
            if state.get(n) == 1:
                cycles.append(" -> ".join(path[path.index(n):] + [n]))
            elif n not in state:
                visit(n, path + [n])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, "\n".join(cycles)
