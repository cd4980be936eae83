"""The package reads like the pipeline, and lower layers never import higher ones: a flow
method must stay usable without the gesture stack, a recogniser without ROS."""

from __future__ import annotations

import ast
from pathlib import Path

import miburi

ORDER = ["utils", "ros", "flow", "gesture", "live", "robot", "bench", "cli"]  # each may import only those before it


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
