"""The package's layers (docs/architecture.md): every project import points down and stands at the top.

Layers, bottom to top::

    stabcheck.model | stabcheck.files   parameters, conditions, constants, control-law model; output files
    sim | proofs | stabcheck.search     numerics, the audit, the convex search and exact decision
    stabcheck.validation                the theorem checked on simulated trajectories
    stabcheck.campaign | stabcheck.design
    stabcheck.report | stabcheck.api    renderers of computed results; the documented Python API
    stabcheck.cli                       argparse commands and the one error boundary

Packages on one level are siblings and never import each other.  ``stabcheck``
itself and ``from stabcheck import __version__`` sit outside the order: it
resolves the API's names lazily, so importing it pulls in nothing.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAYERS: tuple[tuple[str, ...], ...] = (
    ("stabcheck.model", "stabcheck.files"),
    ("sim", "proofs", "stabcheck.search"),
    ("stabcheck.validation",),
    ("stabcheck.campaign", "stabcheck.design"),
    ("stabcheck.report", "stabcheck.api"),
    ("stabcheck.cli",),
    ("stabcheck.__main__",),
)
#: Known exceptions, each with its reason; the list only shrinks.
UPWARD_EXCEPTIONS: dict[tuple[str, str], str] = {}
RANK = {unit: level for level, units in enumerate(LAYERS) for unit in units}


def _unit(module: str) -> str | None:
    """The layer unit a dotted module belongs to (None: the top-level ``stabcheck`` API)."""
    for unit in sorted(RANK, key=len, reverse=True):
        if module == unit or module.startswith(unit + "."):
            return unit
    return None


def _modules() -> dict[str, Path]:
    out = {}
    for top in ("stabcheck", "sim", "proofs"):
        for path in (ROOT / top).rglob("*.py"):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _absolute(module: str, path: Path, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    base = package.split(".")[: len(package.split(".")) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str, path: Path) -> list[tuple[str, int, bool]]:
    """(imported project module, line, at module top?) for every project import of ``module``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    top_level = {id(n) for n in tree.body}
    # imports inside `if TYPE_CHECKING:` at module level also count as top
    for n in tree.body:
        if isinstance(n, ast.If):
            top_level |= {id(m) for m in n.body}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = _absolute(module, path, node)
            names = [target]
            # "from pkg import submodule" imports the submodule
            names += [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in MODULES]
        else:
            continue
        for name in names:
            if name.split(".")[0] in ("stabcheck", "sim", "proofs"):
                found.append((name, node.lineno, id(node) in top_level))
    return found


def test_the_layers_cover_every_module() -> None:
    orphans = [m for m in MODULES if m not in ("stabcheck",) and _unit(m) is None]
    assert not orphans, f"modules outside every layer: {orphans}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down(module: str) -> None:
    unit = _unit(module)
    if unit is None:
        return  # the API: checked by test_api_imports_nothing_eagerly
    bad = []
    for target, line, _ in _imports(module, MODULES[module]):
        other = _unit(target)
        if other is None or other == unit:
            continue  # `from stabcheck import __version__`, or within one unit
        if (module, other) in UPWARD_EXCEPTIONS:
            continue
        if RANK[other] >= RANK[unit]:
            bad.append(f"line {line}: {target} ({other}, level {RANK[other]}) from level {RANK[unit]}")
    assert not bad, f"{module} imports a layer beside or above it:\n" + "\n".join(bad)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_project_imports_stand_at_the_top(module: str) -> None:
    late = [f"line {line}: {target}" for target, line, top in _imports(module, MODULES[module])
            if not top and (module, _unit(target)) not in UPWARD_EXCEPTIONS]
    assert not late, f"{module} imports the project inside a function:\n" + "\n".join(late)


def test_no_file_cycles() -> None:
    graph = {m: {t for t, _, top in _imports(m, p) if top and t in MODULES and t != m}
             for m, p in MODULES.items()}
    # a package's __init__ importing its own submodules is not a cycle of files
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if nxt.startswith(node + ".") or node.startswith(nxt + "."):
                continue
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])
    assert not cycles, "import cycles between files:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_api_imports_nothing_eagerly() -> None:
    """``import stabcheck`` loads no project module (and so no solver or compiler) until a name is used."""
    import subprocess
    import sys

    code = ("import sys, stabcheck; loaded = sorted(m for m in sys.modules if m.startswith(('stabcheck.', 'sim', "
            "'proofs', 'cvxpy', 'numba'))); print(loaded); assert not loaded, loaded; "
            "stabcheck.load_design; assert 'stabcheck.api' in sys.modules")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stdout + done.stderr


def test_docs_architecture_lists_every_module() -> None:
    """docs/architecture.md names every module, so a newcomer's map of the package is complete."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    missing = [m for m in MODULES if f"`{m}`" not in text]
    assert not missing, f"docs/architecture.md does not list: {missing}"
