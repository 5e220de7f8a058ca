"""The package's import graph follows its layers (docs/architecture.md).

Every ``import`` statement in ``sphere_ocp`` is read from the source with ``ast``,
wherever it stands: at the top of a module, inside a function (a lazy import), or
under ``TYPE_CHECKING``. A module may import only modules of its own layer or of a
lower one, and the graph of modules has no circle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "sphere_ocp"

#: From the ground up. A module belongs to the first entry that is its name or a
#: package above it.
LAYERS: tuple[tuple[str, ...], ...] = (
    (
        "sphere_ocp.errors",
        "sphere_ocp.values",
        "sphere_ocp.io",
        "sphere_ocp.interrupts",
        "sphere_ocp.yaml_io",
        "sphere_ocp.state",
        "sphere_ocp.schema",
        "sphere_ocp.results",
    ),
    ("sphere_ocp.codegen",),
    ("sphere_ocp.model",),
    ("sphere_ocp.sim",),
    ("sphere_ocp.ocp",),
    ("sphere_ocp.analysis",),
    ("sphere_ocp.sweep",),
    ("sphere_ocp.control",),
    ("sphere_ocp.plots",),
    ("sphere_ocp.outputs", "sphere_ocp.export_c", "sphere_ocp.design"),
    ("sphere_ocp.cli", "sphere_ocp.api"),
)
#: The package's own ``__init__`` is its front door: it may re-export from any layer.
TOP = "sphere_ocp"


def module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def layer_of(name: str) -> int | None:
    for i, group in enumerate(LAYERS):
        for g in group:
            if name == g or name.startswith(g + "."):
                return i
    return None


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """Modules of the package that ``name`` imports, lazy or not."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_pkg = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(tree):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # ``from pkg import sub`` imports the module pkg.sub where there is one,
            # else a name defined in pkg itself
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod
                       for a in node.names]  # fmt: skip
        for t in targets:
            # the deepest module of the package that the name lies in
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t != name and t.startswith("sphere_ocp"):
                out.add(t)
    return out


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {n: imports_of(n, p, known) for n, p in mods.items()}


def test_every_module_has_a_layer():
    missing = [n for n in modules() if n != TOP and layer_of(n) is None]
    assert not missing, f"modules without a layer in LAYERS: {missing}"


def test_no_import_points_upward():
    bad = []
    for mod, deps in graph().items():
        if mod == TOP:
            continue
        mine = layer_of(mod)
        for dep in sorted(deps):
            if dep == TOP:
                bad.append(f"{mod} -> {dep} (the package's front door)")
                continue
            theirs = layer_of(dep)
            if theirs is not None and mine is not None and theirs > mine:
                bad.append(f"{mod} (layer {mine}) -> {dep} (layer {theirs})")
    assert not bad, "imports that point upward:\n" + "\n".join(bad)


def find_cycle(g: dict[str, set[str]]) -> list[str] | None:
    """A circle of the directed graph ``g``, or None (iterative depth-first search)."""
    state: dict[str, int] = {}
    for start in sorted(g):
        if state.get(start):
            continue
        stack = [(start, iter(sorted(g[start])))]
        path = [start]
        state[start] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                state[node] = 2
                stack.pop()
                path.pop()
                continue
            if nxt not in g:
                continue
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            if not state.get(nxt):
                state[nxt] = 1
                stack.append((nxt, iter(sorted(g[nxt]))))
                path.append(nxt)
    return None


@pytest.mark.slow
def test_no_circle():
    cycle = find_cycle(graph())
    assert cycle is None, "import circle: " + " -> ".join(cycle or [])


@pytest.mark.parametrize(
    "g, has_cycle",
    [
        ({"a": {"b"}, "b": {"c"}, "c": set()}, False),
        ({"a": {"b"}, "b": {"c"}, "c": {"a"}}, True),
        ({"a": {"a2"}, "a2": set(), "b": {"a"}}, False),
    ],
)
def test_cycle_finder_itself(g, has_cycle):
    assert (find_cycle(g) is not None) == has_cycle


def test_lazy_imports_are_seen(tmp_path):
    src = "def f():\n    from sphere_ocp.cli import main\n    return main\n"
    p = tmp_path / "m.py"
    p.write_text(src)
    assert imports_of("sphere_ocp.model.x", p, {"sphere_ocp.cli"}) == {"sphere_ocp.cli"}
