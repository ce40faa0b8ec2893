"""The package's layering, read from its source with ast (every import, a function's own
included): the deck only validates, the kernels stand alone, the serial time loop never names
the MPI engine, and no two modules import each other, directly or round a circle.

Bottom to top: kernels; state (the kernel ABI) and physics (contact law, mixing, time step);
io and deck; solver (the serial loop); scene; parallel.engine (wraps a Simulation); stages; cli.
parallel.comm (the process world: is this rank the writer, how many ranks) is a leaf that any
layer may ask.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "cratersim"


def _modules() -> dict[str, tuple[Path, bool]]:
    out = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(PKG.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        out[".".join(parts)] = (p, is_pkg)
    return out


MODULES = _modules()


def _targets(mod: str, is_pkg: bool, node) -> set[str]:
    """The cratersim modules an import statement loads (a name imported from a package is its
    submodule where there is one)."""
    found = set()
    if isinstance(node, ast.Import):
        found = {a.name for a in node.names}
    else:
        if node.level:
            base = mod.split(".") if is_pkg else mod.split(".")[:-1]
            base = base[: len(base) - (node.level - 1)]
            tgt = ".".join(base + ([node.module] if node.module else []))
        else:
            tgt = node.module or ""
        for a in node.names:
            full = f"{tgt}.{a.name}"
            found.add(full if full in MODULES else tgt)
    return {t for t in found if t in MODULES and t != mod}


def _graph() -> dict[str, set[str]]:
    g = {}
    for mod, (path, is_pkg) in MODULES.items():
        g[mod] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                g[mod] |= _targets(mod, is_pkg, node)
    return g


GRAPH = _graph()


def _imports(mod: str) -> set[str]:
    return GRAPH[mod]


def _under(mod: str, prefixes) -> bool:
    return any(mod == p or mod.startswith(p + ".") for p in prefixes)


def _offending(mods, forbidden) -> list[str]:
    return sorted(f"{m} imports {t}" for m in mods for t in _imports(m) if _under(t, forbidden))


def _cycles() -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, comps = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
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
                comps.append(sorted(comp))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    return comps


def test_the_graph_sees_the_imports():
    """The reader resolves relative, absolute and function-local imports."""
    assert "cratersim.kernels" in _imports("cratersim.solver")
    assert "cratersim.kernels.jit" in _imports("cratersim.kernels.contact")
    assert "cratersim.parallel.engine" in _imports("cratersim.parallel")  # a function's own import
    assert "cratersim.physics.contact" in _imports("cratersim.stages.check")  # a function-local one
    assert "cratersim.io.files" in _imports("cratersim.deck")


def test_kernels_import_nothing_of_cratersim():
    """The kernels package stands alone: its files import each other, nothing else of cratersim."""
    kernels = [m for m in MODULES if _under(m, ["cratersim.kernels"])]
    assert len(kernels) > 5
    bad = [f"{m} imports {t}" for m in kernels for t in _imports(m) if not _under(t, ["cratersim.kernels"])]
    assert bad == []


def test_state_and_physics_stay_below_the_time_loop():
    low = ["cratersim.state"] + [m for m in MODULES if _under(m, ["cratersim.physics"])]
    above = ["cratersim.solver", "cratersim.scene", "cratersim.stages", "cratersim.parallel.engine",
             "cratersim.deck", "cratersim.io", "cratersim.cli"]
    assert _offending(low, above) == []


def test_solver_never_names_parallel():
    """The stage chooses the stepper (parallel.stepper): the serial loop knows no MPI."""
    assert _offending(["cratersim.solver", "cratersim.state"], ["cratersim.parallel"]) == []


def test_nothing_below_the_engine_imports_it():
    below = [m for m in MODULES if not _under(m, ["cratersim.parallel", "cratersim.stages", "cratersim.cli",
                                                  "cratersim.checkdeck", "cratersim.restart", "cratersim.demo",
                                                  "cratersim.verify", "cratersim.analysis"])]
    assert _offending(below, ["cratersim.parallel.engine", "cratersim.parallel.decomp"]) == []


def test_io_does_not_reach_into_the_time_loop():
    """Checkpoint loading returns data (io.files.read_state); Simulation.from_checkpoint assembles it."""
    io = [m for m in MODULES if _under(m, ["cratersim.io"])]
    assert _offending(io, ["cratersim.solver", "cratersim.scene", "cratersim.stages", "cratersim.parallel.engine"]) == []


def test_deck_imports_nothing_of_the_solver():
    assert _offending(["cratersim.deck"], ["cratersim.solver", "cratersim.parallel.engine", "cratersim.kernels"]) == []


def test_deck_imports_nothing_of_the_stages():
    assert _offending(["cratersim.deck"], ["cratersim.stages", "cratersim.scene"]) == []


def test_no_import_circle():
    assert _cycles() == []


def test_every_import_of_cratersim_names_a_module():
    """A relative import that names no module (say `.parallel.comm` from inside kernels/) would
    fail only when that line runs: here it fails at once."""
    bad = []
    for mod, (path, is_pkg) in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("cratersim")):
                if node.level:
                    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    tgt = ".".join(base + ([node.module] if node.module else []))
                else:
                    tgt = node.module
                if tgt not in MODULES and not (PKG.parent / tgt.replace(".", "/")).is_dir():  # (a namespace package)
                    bad.append(f"{mod}:{node.lineno} imports {tgt}")
            elif isinstance(node, ast.Import):
                bad += [f"{mod}:{node.lineno} imports {a.name}" for a in node.names
                        if a.name.startswith("cratersim") and a.name not in MODULES]
    assert bad == []
