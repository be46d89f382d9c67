"""The house's rules, checked on the source: no import circle between granslip's modules,
the engine imports nothing above it, and no module grows past ~400 lines (a warning that
names it: a module is split by concept, not by a count) or 600 (an error)."""

import ast
import warnings
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"


def _modules() -> dict[str, Path]:
    out = {}
    for path in (SRC / "granslip").rglob("*.py"):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(path: Path, modules: dict, top_level_only: bool) -> set[str]:
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # "from pkg import mod" imports the module pkg.mod where there is one
            names = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules
                     else node.module for a in node.names]
        else:
            continue
        found.update(n for n in names if n in modules)
    return found


def test_no_import_circle():
    modules = _modules()
    graph = {m: _imports(p, modules, top_level_only=True) - {m} for m, p in modules.items()}
    state: dict[str, int] = {}  # 1: on the path, 2: done

    def visit(m, path):
        state[m] = 1
        for n in sorted(graph[m]):
            # a package's own submodules importing each other through it are no circle
            if state.get(n) == 1 and not m.startswith(n + "."):
                raise AssertionError("import circle: " + " -> ".join(path + [n]))
            if n not in state:
                visit(n, path + [n])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])


def test_the_engine_imports_nothing_above_it():
    modules = _modules()
    above = ("granslip.protocol", "granslip.analysis", "granslip.config", "granslip.io",
             "granslip.cli", "granslip.sweep")
    for m, path in modules.items():
        if m.startswith("granslip.engine"):
            bad = [n for n in _imports(path, modules, top_level_only=False)
                   if n.startswith(above)]
            assert not bad, f"{m} imports {bad}"


def test_no_module_past_about_400_lines():
    sizes = {m: len(p.read_text().splitlines()) for m, p in _modules().items()}
    for m, n in sorted(sizes.items()):
        if n > 440:
            warnings.warn(f"{m} has {n} lines: does it hold more than one concept?",
                          stacklevel=1)
    too_long = {m: n for m, n in sizes.items() if n > 600}
    assert not too_long, too_long
