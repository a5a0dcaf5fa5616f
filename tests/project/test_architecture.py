"""The import graph of steerfeel and identification, read statically from the source (no module is imported).

Rules (docs/architecture.md):

(a) no import cycle between modules (a package's ``__init__`` importing its
    own submodules is not one; a submodule importing a name of its parent
    package that is really a sibling module is an edge to that sibling);
(b) the model layer (``steerfeel/*`` but ``steerfeel/cli`` and
    ``steerfeel/plots``) imports neither ``identification``, ``matplotlib``,
    ``steerfeel.plots`` nor ``steerfeel.cli``;
(c) ``steerfeel/plots/*`` imports neither ``identification`` nor the CLI;
(d) ``identification/*`` does not import ``steerfeel.cli``;
(e) no module of steerfeel/, identification/, experiments/ or benchmarks/
    imports another module's private name (``from m import _x``, or
    ``m._x`` where ``m`` is an imported project module).

Imports at module level and inside functions both count; relative imports
are resolved; ``from pkg import name`` is an edge to ``pkg.name`` when that
is a module.  Every failure names the file, the line and the edge.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("steerfeel", "identification")
SCRIPT_DIRS = ("experiments", "benchmarks")


@dataclass(frozen=True)
class Import:
    """One imported thing: ``target`` (dotted module, or module.name), its line, and the names taken from it."""

    source: str  # importing module (dotted)
    path: Path
    line: int
    module: str  # the module imported from (resolved, dotted)
    name: str | None  # the name of ``from module import name`` (None for ``import module``)
    alias: str  # the local name bound


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


@cache
def project_modules() -> dict:
    """``dotted name -> path`` of every module of the packages (and the scripts)."""
    out = {}
    for top in PACKAGES + SCRIPT_DIRS:
        base = ROOT / top
        if not base.is_dir():
            continue
        for path in sorted(base.rglob("*.py")):
            if any(part.startswith(".") or part == "__pycache__" for part in path.relative_to(ROOT).parts):
                continue
            out[_module_name(path)] = path
    return out


def _is_package(mod: str) -> bool:
    path = project_modules().get(mod)
    return path is not None and path.name == "__init__.py"


def _resolve_relative(source: str, is_pkg: bool, level: int, module: str | None) -> str:
    parts = source.split(".")
    base = parts if is_pkg else parts[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


@cache
def imports_of(mod: str) -> tuple:
    """Every import statement of module ``mod`` (module level and inside functions)."""
    path = project_modules()[mod]
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                out.append(Import(mod, path, node.lineno, a.name, None, a.asname or a.name.split(".")[0]))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                target = _resolve_relative(mod, _is_package(mod), node.level, node.module)
            else:
                target = node.module or ""
            for a in node.names:
                out.append(Import(mod, path, node.lineno, target, a.name, a.asname or a.name))
    return tuple(out)


def _edge_target(imp: Import, _seen=()) -> str:
    """The module an import depends on.

    ``pkg.name`` when that is a module; for a name a package's ``__init__``
    re-exports from one of its submodules, that submodule; else the module.
    """
    if imp.name is not None and imp.name != "*":
        sub = f"{imp.module}.{imp.name}"
        if sub in project_modules():
            return sub
        if _is_package(imp.module) and imp.module not in _seen:
            for inner in imports_of(imp.module):
                if inner.alias == imp.name and _in(inner.module, imp.module) and inner.module != imp.module:
                    return _edge_target(inner, _seen + (imp.module,))
    return imp.module


def _where(imp: Import) -> str:
    return f"{imp.path.relative_to(ROOT)}:{imp.line}"


def _edge_text(imp: Import) -> str:
    what = imp.module if imp.name is None else f"{imp.module} import {imp.name}"
    return f"{_where(imp)}: {imp.source} -> {what}"


def _layer_modules(prefix: str) -> list:
    return [m for m in project_modules() if m == prefix or m.startswith(prefix + ".")]


def _in(target: str, prefix: str) -> bool:
    return target == prefix or target.startswith(prefix + ".")


# ---------------------------------------------------------------------------------------------------------------
# (a) cycles
# ---------------------------------------------------------------------------------------------------------------


def module_graph() -> dict:
    """``module -> {imported project module: first Import}`` over steerfeel and identification."""
    mods = [m for m in project_modules() if m.split(".")[0] in PACKAGES]
    graph = {m: {} for m in mods}
    for m in mods:
        for imp in imports_of(m):
            target = _edge_target(imp)
            if target not in graph or target == m:
                continue
            if _is_package(m) and _in(target, m):
                continue  # a package's __init__ importing its own submodules
            if _is_package(target) and _in(m, target):
                # a submodule importing its parent package: an edge only to the sibling named, if it is one
                # (resolved by _edge_target); a name of the __init__ itself is no edge back into the package
                continue
            graph[m].setdefault(target, imp)
    return graph


def _cycles(graph: dict) -> list:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, on_stack, stack, out = {}, {}, set(), [], []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    graph = module_graph()
    problems = []
    for comp in _cycles(graph):
        members = set(comp)
        edges = [_edge_text(graph[a][b]) for a in comp for b in sorted(graph[a]) if b in members]
        problems.append("import cycle among " + ", ".join(comp) + ":\n    " + "\n    ".join(edges))
    assert not problems, "\n".join(problems)


def test_cycle_detection_sees_a_cycle():
    graph = {"a": {"b": None}, "b": {"c": None}, "c": {"a": None}, "d": {"a": None}}
    assert _cycles(graph) == [["a", "b", "c"]]


# ---------------------------------------------------------------------------------------------------------------
# (b) - (d) layers
# ---------------------------------------------------------------------------------------------------------------

FORBIDDEN = {
    "model": ("identification", "matplotlib", "steerfeel.plots", "steerfeel.cli"),
    "plots": ("identification", "steerfeel.cli"),
    "identification": ("steerfeel.cli",),
}


def _layer(mod: str) -> str | None:
    if _in(mod, "steerfeel.cli"):
        return None
    if _in(mod, "steerfeel.plots"):
        return "plots"
    if _in(mod, "steerfeel"):
        return "model"
    if _in(mod, "identification"):
        return "identification"
    return None


def _layer_violations() -> list:
    out = []
    for mod in project_modules():
        layer = _layer(mod)
        if layer is None:
            continue
        for imp in imports_of(mod):
            target = _edge_target(imp)
            names = [target, imp.module]
            if imp.name is not None:
                names.append(f"{imp.module}.{imp.name}")
            for bad in FORBIDDEN[layer]:
                if any(_in(n, bad) for n in names):
                    out.append(f"{_edge_text(imp)}: the {layer} layer must not import {bad}")
                    break
    return out


def test_layers():
    problems = _layer_violations()
    assert not problems, "\n".join(problems)


# ---------------------------------------------------------------------------------------------------------------
# (e) private names
# ---------------------------------------------------------------------------------------------------------------


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _project(module: str) -> bool:
    return module.split(".")[0] in PACKAGES + SCRIPT_DIRS


def _private_violations(mod: str) -> list:
    out = []
    imps = imports_of(mod)
    modules_bound = {}  # local name -> project module it is bound to
    for imp in imps:
        if not _project(imp.module):
            continue
        if imp.name is None:
            if imp.alias == imp.module.split(".")[0] and imp.alias != imp.module:
                modules_bound[imp.alias] = imp.alias  # ``import a.b`` binds ``a``
            else:
                modules_bound[imp.alias] = imp.module
            for part in imp.module.split(".")[1:]:
                if _private(part):
                    out.append(f"{_edge_text(imp)}: imports a private module")
        else:
            sub = f"{imp.module}.{imp.name}"
            if sub in project_modules():
                modules_bound[imp.alias] = sub
            if _private(imp.name) and imp.module != mod:
                out.append(f"{_edge_text(imp)}: imports the private name {imp.name}")
    if not modules_bound:
        return out
    tree = ast.parse(project_modules()[mod].read_text(encoding="utf-8"))
    path = project_modules()[mod]
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr):
            chain, base = [node.attr], node.value
            while isinstance(base, ast.Attribute):
                chain.append(base.attr)
                base = base.value
            if not isinstance(base, ast.Name) or base.id not in modules_bound:
                continue
            owner = modules_bound[base.id]
            for part in reversed(chain[1:]):  # ``a.b._x``: the module a.b
                if f"{owner}.{part}" in project_modules():
                    owner = f"{owner}.{part}"
                else:
                    break
            if owner != mod:
                out.append(
                    f"{path.relative_to(ROOT)}:{node.lineno}: {mod} -> {owner}.{node.attr}: uses the "
                    f"private name {node.attr} of another module"
                )
    return out


def test_no_private_imports():
    problems = []
    for mod in sorted(project_modules()):
        problems += _private_violations(mod)
    assert not problems, f"{len(problems)} private-name imports:\n" + "\n".join(problems)


def test_private_detection():
    import textwrap

    src = textwrap.dedent("""
        import steerfeel.io as sio
        from steerfeel.io import _src
        def f():
            return sio._short("x")
    """)
    tree = ast.parse(src)
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for a in n.names]
    attrs = [n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)]
    assert any(_private(n) for n in names) and any(_private(a) for a in attrs)


def test_the_graph_reads_every_module():
    mods = project_modules()
    assert "steerfeel.files" in mods and "identification.fit.procedure" in mods
    # function-level imports are seen: procedure imports snr inside identify
    assert any(_edge_target(i) == "identification.fit.snr" for i in imports_of("identification.fit.procedure"))
    # ``from pkg import submodule`` resolves to the submodule
    assert _edge_target(Import("x", ROOT, 1, "identification.fit", "snr", "snr")) == "identification.fit.snr"
