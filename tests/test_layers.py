"""The house's layering, checked the way Python runs it: no import circle, and each layer loads only the layers and
engines below it — read from the source with ``ast``, and confirmed by importing each layer in a fresh interpreter.

The static graph has an edge A → B for every import of a project module B in A, top-level (run when A is imported)
or inside a function (run later), and an edge A → P for every package P above B that A is not itself inside:
importing ``models.arms.lwr`` runs ``models/arms/__init__.py`` first. A module's import of its own package
(``from pkg import x`` in ``pkg/part.py``) is an edge too: it needs that ``__init__`` to have run.
A circle of top-level edges fails at import; a function-level edge that closes one is the usual way to hide it.
Imports under ``if TYPE_CHECKING:`` never run and are not edges; ``importlib.import_module`` is not seen by ``ast``:
the fresh-interpreter checks see it.

Each check is also run on a tiny planted package (``_plant``) that breaks it, to show that it can fail.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("coopsim", "controller", "sim", "models", "experiments")
ENGINES = ("mujoco", "pinocchio")
SUBLAYERS = ("coopsim.scenario", "coopsim.envs")
"""Subpackages that are a layer of their own (everything else is the layer of its top-level package)."""
#: layer → what its modules may load (project layers and engines), directly or through any module they import
ALLOWED = {
    "coopsim": {"coopsim"},
    "controller": {"coopsim", "controller"},
    "models": {"coopsim", "models", "mujoco"},
    "coopsim.scenario": {"coopsim", "coopsim.scenario", "controller", "models"},
    "sim": {"coopsim", "coopsim.scenario", "controller", "models", "sim", *ENGINES},
    "experiments": {*PACKAGES, *SUBLAYERS, *ENGINES} - {"coopsim.envs"},
    # the environments stand above everything (they run scenarios through sim and take designs from experiments)
    "coopsim.envs": {*PACKAGES, *SUBLAYERS, *ENGINES},
}
#: Graph: module → {imported module or engine: imported at top level (rather than only inside a function)?}
Graph = dict[str, dict[str, bool]]


def layer_of(module: str, sublayers: Iterable[str] = SUBLAYERS) -> str:
    """The layer of a module (or an engine's name, for an engine's module)."""
    for sub in sublayers:
        if module == sub or module.startswith(f"{sub}."):
            return sub
    return module.split(".")[0]


def _ancestors(module: str) -> list[str]:
    """The packages above ``module``, outermost first: importing it runs their ``__init__`` before it."""
    parts = module.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def find_modules(root: Path, packages: Iterable[str]) -> dict[str, Path]:
    modules = {}
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return modules


def _is_type_checking(node: ast.AST) -> bool:
    test = node.test if isinstance(node, ast.If) else None
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def read_imports(module: str, path: Path, modules: Mapping[str, Path],
                 engines: Iterable[str]) -> list[tuple[str, bool]]:
    """(imported project module or engine, at top level?) for every import in ``path`` (the module ``module``)."""
    engines = set(engines)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out: list[tuple[str, bool]] = []

    def resolve(name: str) -> str | None:
        if name.split(".")[0] in engines:
            return name.split(".")[0]
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    def visit(node: ast.AST, top: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if _is_type_checking(child):  # never runs: visit only its else branch
                for branch in child.orelse:
                    visit(ast.Module(body=[branch], type_ignores=[]), top)
                continue
            if isinstance(child, ast.Import):
                out.extend((m, top) for a in child.names if (m := resolve(a.name)))
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:  # relative: from the module's package, one level up per extra dot
                    anchor = package.split(".")[: len(package.split(".")) - child.level + 1]
                    base = ".".join([*anchor, *([base] if base else [])])
                for a in child.names:  # `from pkg import module` imports pkg.module
                    if m := resolve(f"{base}.{a.name}") or resolve(base):
                        out.append((m, top))
            visit(child, top and not isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda))

    visit(ast.parse(path.read_text()), True)
    return out


def build_graph(root: Path = ROOT, packages: Iterable[str] = PACKAGES, engines: Iterable[str] = ENGINES) -> Graph:
    """The import graph of every module of ``packages`` under ``root`` (see the module docstring for its edges)."""
    modules = find_modules(root, packages)
    graph: Graph = {m: {} for m in modules}
    for m, path in modules.items():
        inside = set(_ancestors(m))
        for target, top in read_imports(m, path, modules, engines):
            for t in (target, *(p for p in _ancestors(target) if p not in inside)):
                if t != m:
                    graph[m][t] = graph[m].get(t, False) or top
    return graph


def find_cycle(graph: Graph) -> list[str] | None:
    """One import circle (its modules, the first repeated at the end), or None; every edge, top-level or not."""
    state: dict[str, int] = {}  # 1: on the DFS stack, 2: done
    stack: list[str] = []

    def dfs(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(t for t in graph.get(node, ()) if t in graph):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := dfs(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := dfs(node)):
            return found
    return None


def find_loads(graph: Graph, module: str, top_only: bool) -> dict[str, list[str]]:
    """What importing ``module`` loads (with ``top_only``; else what it may load once its functions run): each
    reached module or engine → the shortest chain of imports from ``module`` to it."""
    start = [*_ancestors(module), module]
    paths = {m: [m] for m in start}
    todo = list(start)
    while todo:
        node = todo.pop(0)
        for nxt, top in sorted(graph.get(node, {}).items()):
            if nxt not in paths and (top or not top_only):
                paths[nxt] = [*paths[node], nxt]
                todo.append(nxt)
    return paths


def find_breaches(graph: Graph, layer: str, allowed: Mapping[str, set[str]], top_only: bool,
                  sublayers: Iterable[str] = SUBLAYERS) -> list[str]:
    """Each module or engine the modules of ``layer`` load that its layer may not: one shortest chain to each,
    transitively through top-level imports (``top_only``), or through the layer's own direct imports."""
    sublayers = tuple(sublayers)
    chains: dict[str, list[str]] = {}
    for m in sorted(m for m in graph if layer_of(m, sublayers) == layer):
        reached = find_loads(graph, m, top_only) if top_only else {t: [m, t] for t in graph[m]}
        for target, chain in reached.items():
            if layer_of(target, sublayers) not in allowed[layer]:
                chains[target] = min(chains.get(target, chain), chain, key=len)
    return [" -> ".join(chain) for _, chain in sorted(chains.items())]


_PROBE = """
import importlib, json, sys, traceback
watch, first = set(sys.argv[1].split(",")), {}
class Probe:  # notes who imports each watched module (the nearest frame outside importlib and this script)
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in watch and name not in first:
            frame = next((f for f, _ in traceback.walk_stack(None) if "importlib" not in f.f_code.co_filename
                          and f.f_code.co_filename != "<string>"), None)
            first[name] = f"{frame.f_globals.get('__name__')}:{frame.f_lineno}" if frame else "the probe"
        return None
sys.meta_path.insert(0, Probe())
for module in sys.argv[2:]:
    importlib.import_module(module)
exec(sys.stdin.read())
late = [m for m in sys.modules if m.split(".")[0] in watch and m not in first]  # put there without a finder
print(json.dumps({"loaded": [m for m in first if m in sys.modules] + late, "first": first}))
"""


def load_in_fresh_interpreter(modules: Iterable[str], watch: Iterable[str], then: str = "",
                              path: Path = ROOT) -> dict:
    """Import ``modules`` in a new Python, run the code ``then``; the modules of the ``watch`` packages it loaded
    (``loaded``, in the order their imports began) and who imported each (``first``: module → importer:line)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(path), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", _PROBE, ",".join(watch), *modules], input=then, text=True,
                          capture_output=True, env=env, cwd=path, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-4000:]
    return json.loads(done.stdout.splitlines()[-1])


def find_runtime_breaches(report: dict, layer: str, allowed: Mapping[str, set[str]],
                          sublayers: Iterable[str] = SUBLAYERS) -> list[str]:
    """Each layer or engine a fresh interpreter loaded that ``layer`` may not, with who imported it first."""
    sublayers = tuple(sublayers)
    firsts: dict[str, str] = {}
    for m in report["loaded"]:
        firsts.setdefault(layer_of(m, sublayers), m)
    return [f"{b} (first {m}, imported by {report['first'].get(m, 'the interpreter')})"
            for b, m in sorted(firsts.items()) if b not in allowed[layer]]


# --- the project -------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def graph() -> Graph:
    return build_graph()


def test_no_import_circle_at_all(graph):
    """Every import, top-level and inside functions, and each package a module's imports run: no circle of
    project modules. (A package's ``__init__`` importing its own submodules is none: they import it no more.)"""
    cycle = find_cycle(graph)
    assert cycle is None, f"import circle: {' -> '.join(cycle)}"


def test_the_layers_allowed_are_closed_downwards():
    """What a layer may import imports only what the layer may (engines aside: ``models`` uses MuJoCo to build what
    ``coopsim.scenario`` reads without it), so that checking each module's own imports covers every chain of them."""
    for layer, allowed in ALLOWED.items():
        for below in allowed & set(ALLOWED):
            assert ALLOWED[below] - set(ENGINES) <= allowed, f"{layer} may import {below}, which may import more"


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_each_layer_imports_only_the_layers_below_it(graph, layer):
    """Every import in a layer's own code, top-level or inside a function, is of a layer it may load (the allowed
    sets are closed downwards, so no chain of such imports leaves them either)."""
    bad = find_breaches(graph, layer, ALLOWED, top_only=False)
    assert not bad, f"layer {layer!r} may import only {sorted(ALLOWED[layer])}: " + "; ".join(bad)


def _layers(layers: Iterable[str]) -> list:
    return sorted(layers)


@pytest.mark.parametrize("layer", _layers(ALLOWED))
def test_importing_a_layer_loads_only_the_layers_below_it(graph, layer):
    """Through every top-level import, transitively, and the packages those imports run: a layer's modules load no
    layer or engine it may not (``coopsim.scenario`` no engine, though ``models`` may use one)."""
    bad = find_breaches(graph, layer, ALLOWED, top_only=True)
    assert not bad, f"importing layer {layer!r} loads what it may not (allowed: {sorted(ALLOWED[layer])}): " + \
        "; ".join(bad)


@pytest.mark.parametrize("layer", _layers(set(ALLOWED) - {"experiments"}))  # experiments may load everything
def test_a_fresh_interpreter_confirms_each_layer(graph, layer):
    """Importing every module of the layer in a new Python loads nothing it may not: the import graph as Python
    runs it, ``importlib`` calls included."""
    report = load_in_fresh_interpreter(sorted(m for m in graph if layer_of(m) == layer), (*PACKAGES, *ENGINES))
    bad = find_runtime_breaches(report, layer, ALLOWED)
    assert not bad, f"importing layer {layer!r} loads what it may not (allowed: {sorted(ALLOWED[layer])}): " + \
        "; ".join(bad)


def test_reading_every_scenario_loads_no_engine():
    """A scenario is a description: reading every built-in and shipped scenario and its design problem runs no
    engine (the paths a scenario's functions take, which the import checks do not follow)."""
    read_all = ("from coopsim.resources import list_builtin_names\n"
                "from coopsim.scenario import SCENARIOS, load_scenario\n"
                "for name in (*SCENARIOS, *list_builtin_names('scenario')):\n"
                "    load_scenario(name).design_config()\n")
    report = load_in_fresh_interpreter(["coopsim.scenario"], (*PACKAGES, *ENGINES), then=read_all)
    bad = find_runtime_breaches(report, "coopsim.scenario", ALLOWED)
    assert not bad, f"reading the scenarios loads what coopsim.scenario may not: {'; '.join(bad)}"


# --- each check fails on a planted breach ------------------------------------------------------------------------
def _plant(root: Path, files: Mapping[str, str]) -> Path:
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    return root


def test_the_cycle_check_sees_a_circle_through_a_package_and_its_submodule(tmp_path):
    """``models.arms``'s former shape: the package loads a submodule inside a function, the submodule imports the
    package's names. Re-exports and sibling imports inside a package are no circle."""
    _plant(tmp_path, {
        "reg/__init__.py": "HELPER = 1\n\ndef get():\n    from reg import part\n    return part\n",
        "reg/part.py": "from reg import HELPER\n",
        "ok/__init__.py": "from ok.a import X\n",
        "ok/a.py": "from ok.b import Y as X\n",
        "ok/b.py": "Y = 1\n",
    })
    assert find_cycle(build_graph(tmp_path, ["reg"])) == ["reg", "reg.part", "reg"]
    assert find_cycle(build_graph(tmp_path, ["ok"])) is None
    assert find_cycle({"a": {"b": True}, "b": {"c": False}, "c": {"a": True}}) == ["a", "b", "c", "a"]


def test_the_layer_checks_see_an_engine_loaded_through_a_lower_layer(tmp_path):
    """``desc`` may import ``base`` but load no engine; ``base.builder`` imports the engine at top level (a breach
    seen only transitively), ``base.lazy`` inside a function and under TYPE_CHECKING (no breach at import)."""
    _plant(tmp_path, {
        "fakeengine/__init__.py": "",
        "base/__init__.py": "",
        "base/builder.py": "import fakeengine\n",
        "base/lazy.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import fakeengine\n\n"
                        "def build():\n    import fakeengine\n",
        "desc/__init__.py": "",
        "desc/reader.py": "from base import lazy\n",
        "desc/scene.py": "from base.builder import fakeengine\nimport desc.reader\n",
        "desc/upward.py": "def f():\n    import top\n",
        "top/__init__.py": "",
    })
    allowed = {"desc": {"desc", "base"}, "base": {"base", "fakeengine"}, "top": {"top", "desc", "base"}}
    graph = build_graph(tmp_path, ["base", "desc", "top"], engines=["fakeengine"])
    assert graph["desc.scene"] == {"base.builder": True, "base": True, "desc.reader": True}
    assert graph["base.lazy"] == {"fakeengine": False}
    assert find_breaches(graph, "desc", allowed, top_only=False) == ["desc.upward -> top"]
    assert find_breaches(graph, "desc", allowed, top_only=True) == ["desc.scene -> base.builder -> fakeengine"]
    assert find_breaches(graph, "base", allowed, top_only=True) == []

    report = load_in_fresh_interpreter(["desc.reader"], ["desc", "base", "fakeengine"], path=tmp_path)
    assert find_runtime_breaches(report, "desc", allowed) == []
    report = load_in_fresh_interpreter(["desc.scene"], ["desc", "base", "fakeengine"], path=tmp_path)
    assert find_runtime_breaches(report, "desc", allowed) == [
        "fakeengine (first fakeengine, imported by base.builder:1)"]
    report = load_in_fresh_interpreter(["desc.reader"], ["desc", "base", "fakeengine"], path=tmp_path,
                                       then="import base.lazy\nbase.lazy.build()\n")
    assert find_runtime_breaches(report, "desc", allowed) == ["fakeengine (first fakeengine, imported by base.lazy:6)"]
