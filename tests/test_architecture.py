"""The package's layers (docs/design.md, "Architecture"): imports go down the layer order only, with no cycle.

Every module of ``guapo_robosuite`` and ``guapo_robosuite_cli`` is read with :mod:`ast`, and every import of the
package it makes -- at module level, inside a function, under ``if TYPE_CHECKING:`` alike -- is mapped to the layer
of :data:`LAYERS` that holds the imported module. A module may import from its own layer and from layers below it;
an import from a layer above, an import of a module the package does not have, and a module that belongs to no layer
all fail, naming the module, the line and the import. The graph of imports between layers must also be acyclic
(which the order implies; checked on its own so that a cycle is reported as one). The checker is itself tested on
small in-memory sources, so that a test that cannot fail would show.

The layers without the simulator (errors, keys, config, seeding, geometry, io, models, controllers but ``lean_osc``
and ``lean_impedance``, perception) must not import robosuite or MuJoCo: checked on the sources, and in a fresh
interpreter that imports them without the package's ``__init__`` (which imports robosuite to register PegInHole).

Two rules of shape, read from the same sources: no module takes a private (``_name``) name of another module of the
package, by import or as an attribute of an imported module; and no module is longer than
:data:`MAX_MODULE_LINES` lines (one job per module), with no exception.

Two rules of cycles beyond the layers': the top-level folders (``guapo_robosuite.X``, a subpackage or a module) import
each other without a cycle, every import counted wherever it stands (:func:`folder_cycles`); and inside a folder the
imports that run when a module is loaded (module level, outside ``if TYPE_CHECKING:``) form no cycle
(:func:`runtime_cycles`).
"""

from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("guapo_robosuite", "guapo_robosuite_cli")
ROOT = "guapo_robosuite"

#: The layers, bottom to top. A module belongs to the layer of the longest name that is the module or a package
#: above it, except that ``guapo_robosuite`` (the package ``__init__``, which registers PegInHole) holds only itself.
LAYERS: tuple[str, ...] = (
    "guapo_robosuite.verbosity",
    "guapo_robosuite.errors",
    "guapo_robosuite.lazy",
    "guapo_robosuite.compat",
    "guapo_robosuite.keys",
    "guapo_robosuite.methods",
    "guapo_robosuite.config",
    "guapo_robosuite.seeding",
    "guapo_robosuite.geometry",
    "guapo_robosuite.io",
    "guapo_robosuite.models",
    "guapo_robosuite.controllers",
    "guapo_robosuite.perception",
    "guapo_robosuite.environments",
    "guapo_robosuite",
    "guapo_robosuite.demos",
    "guapo_robosuite.perception_training",
    "guapo_robosuite.vae",
    "guapo_robosuite.guapo",
    "guapo_robosuite.sac",
    "guapo_robosuite.training",
    "guapo_robosuite.experiments",
    "guapo_robosuite.benchmarks",
    "guapo_robosuite.cli",
    "guapo_robosuite_cli",
)

#: Modules (and packages, with all below them) that import neither robosuite nor MuJoCo, anywhere.
SIMULATOR_FREE: tuple[str, ...] = (
    "guapo_robosuite.verbosity",
    "guapo_robosuite.errors",
    "guapo_robosuite.lazy",
    "guapo_robosuite.geometry",
    "guapo_robosuite.keys",
    "guapo_robosuite.methods",
    "guapo_robosuite.config",
    "guapo_robosuite.seeding",
    "guapo_robosuite.io",
    "guapo_robosuite.models",
    "guapo_robosuite.controllers",
    "guapo_robosuite.perception",
)
#: ... except these, which build or drive the simulation.
SIMULATOR_FREE_EXCEPT: tuple[str, ...] = ("guapo_robosuite.controllers.lean_osc", "guapo_robosuite.controllers.lean_impedance")
SIMULATOR_PACKAGES = ("robosuite", "mujoco")


@dataclass(frozen=True)
class Import:
    """``module`` imports ``target`` at ``line`` (``target``: the imported module, or the package a name is from)."""

    module: str
    target: str
    line: int


def _under(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def layer_of(module: str) -> int | None:
    """The index in :data:`LAYERS` of the layer that holds ``module``, or None."""
    if module == ROOT:
        return LAYERS.index(ROOT)
    best: int | None = None
    for i, prefix in enumerate(LAYERS):
        if prefix != ROOT and _under(module, prefix) and (best is None or len(prefix) > len(LAYERS[best])):
            best = i
    return best


def module_sources(base: Path = REPO) -> dict[str, tuple[str, bool]]:
    """``{module name: (source, is_package)}`` of every ``.py`` file of :data:`PACKAGES`."""
    out = {}
    for package in PACKAGES:
        for path in sorted((base / package).rglob("*.py")):
            parts = path.relative_to(base).with_suffix("").parts
            is_package = parts[-1] == "__init__"
            out[".".join(parts[:-1] if is_package else parts)] = (path.read_text(encoding="utf-8"), is_package)
    return out


def imports_of(module: str, source: str, is_package: bool, known: Iterable[str]) -> list[Import]:
    """Every import of :data:`PACKAGES` that ``source`` (the text of ``module``) makes, wherever it stands.

    ``from P import name`` imports ``P.name`` when that is a module in ``known``, else ``P`` itself; relative imports
    are resolved against ``module``.
    """
    modules = set(known)
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [Import(module, alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = from_base(module, is_package, node)
            for alias in node.names:
                name = f"{base}.{alias.name}"
                out.append(Import(module, name if name in modules else base, node.lineno))
    return [imp for imp in out if imp.target.split(".")[0] in PACKAGES]


def from_base(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute name of the module that ``node`` (``from X import ...`` in ``module``) imports from."""
    base = node.module or ""
    if node.level:
        here = module.split(".") if is_package else module.split(".")[:-1]
        here = here[:len(here) - node.level + 1]
        base = ".".join([*here, base] if base else here)
    return base


def all_imports(sources: Mapping[str, tuple[str, bool]]) -> list[Import]:
    return [imp for name, (src, is_pkg) in sources.items() for imp in imports_of(name, src, is_pkg, sources)]


def layer_violations(sources: Mapping[str, tuple[str, bool]]) -> list[str]:
    """One message per module without a layer, import of a missing module, and import from a higher layer."""
    problems = [f"{name} belongs to no layer: add it to LAYERS (tests/test_architecture.py) and docs/design.md"
                for name in sources if layer_of(name) is None]
    for imp in all_imports(sources):
        own, theirs = layer_of(imp.module), layer_of(imp.target)
        if imp.target not in sources:
            problems.append(f"{imp.module}:{imp.line} imports {imp.target}, which is no module of the package")
        elif own is not None and theirs is not None and theirs > own:
            problems.append(f"{imp.module}:{imp.line} imports {imp.target}: layer {LAYERS[theirs]!r} is above "
                            f"{imp.module}'s layer {LAYERS[own]!r} (the order is in docs/design.md)")
    return problems


def layer_cycles(imports: Iterable[Import]) -> list[list[str]]:
    """The cycles of the graph of imports between layers (each as its layers, first repeated last)."""
    edges = []
    for imp in imports:
        a, b = layer_of(imp.module), layer_of(imp.target)
        if a is not None and b is not None and a != b:
            edges.append((LAYERS[a], LAYERS[b]))
    return graph_cycles(edges)


def folder_of(module: str) -> str:
    """The top-level folder (or module) of the package that holds ``module``: its first two name parts."""
    return ".".join(module.split(".")[:2])


def folder_cycles(imports: Iterable[Import]) -> list[list[str]]:
    """The cycles of the graph of imports between top-level folders, every import counted (module level, in a
    function, under ``TYPE_CHECKING``), the package ``__init__`` aside (every module runs it first)."""
    return graph_cycles((folder_of(i.module), folder_of(i.target)) for i in imports
                        if folder_of(i.module) != folder_of(i.target) and ROOT not in (i.module, i.target))


def runtime_imports(module: str, source: str, is_package: bool, known: Iterable[str]) -> list[Import]:
    """The imports of :data:`PACKAGES` that run when ``module`` is loaded: its module-level statements (inside
    ``if``/``try`` too), not those in a function or class, and not under ``if TYPE_CHECKING:``."""
    tree = ast.parse(source)
    found: list[ast.stmt] = []

    def walk(body: list[ast.stmt]) -> None:
        for st in body:
            if isinstance(st, ast.Import | ast.ImportFrom):
                found.append(st)
            elif isinstance(st, ast.If):
                if "TYPE_CHECKING" not in ast.unparse(st.test):
                    walk(st.body)
                walk(st.orelse)
            elif isinstance(st, ast.Try):
                for part in (st.body, *(h.body for h in st.handlers), st.orelse, st.finalbody):
                    walk(part)

    walk(tree.body)
    lines = {st.lineno for st in found}
    return [imp for imp in imports_of(module, source, is_package, known) if imp.line in lines]


def runtime_cycles(sources: Mapping[str, tuple[str, bool]]) -> list[list[str]]:
    """The cycles of the load-time imports (:func:`runtime_imports`) between the modules of one folder."""
    edges = [(i.module, i.target) for name, (src, is_pkg) in sources.items()
             for i in runtime_imports(name, src, is_pkg, sources)
             if i.module != i.target and folder_of(i.module) == folder_of(i.target) and i.target in sources]
    return graph_cycles(edges)


def graph_cycles(edges: Iterable[tuple[str, str]]) -> list[list[str]]:
    """The cycles a depth-first search meets in the directed graph ``edges`` (each as its nodes, first repeated
    last); none for an acyclic graph."""
    graph: dict[str, set[str]] = {}
    for a, b in edges:
        graph.setdefault(a, set()).add(b)
    cycles: list[list[str]] = []
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                cycles.append([*path[path.index(nxt):], nxt])
            elif nxt not in state:
                visit(nxt)
        path.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return cycles


def _simulator_free(module: str) -> bool:
    return any(_under(module, p) for p in SIMULATOR_FREE) and not any(_under(module, p) for p in SIMULATOR_FREE_EXCEPT)


def simulator_imports(sources: Mapping[str, tuple[str, bool]]) -> list[str]:
    """``module:line imports name`` for every robosuite / MuJoCo import of a simulator-free module."""
    out = []
    for name, (src, _) in sources.items():
        if not _simulator_free(name):
            continue
        for node in ast.walk(ast.parse(src)):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
            out += [f"{name}:{node.lineno} imports {n}" for n in names if n.split(".")[0] in SIMULATOR_PACKAGES]
    return out


def is_private(name: str) -> bool:
    """``_name`` is private; a dunder (``__version__``, ``__future__``) is not."""
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _bound_modules(tree: ast.AST, module: str, is_package: bool, known: Mapping[str, object]) -> dict[str, str]:
    """The local names that ``module``'s imports bind to modules of the package: ``{local name: module}``."""
    bound = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                top = alias.name.split(".")[0]
                if top in PACKAGES:  # ``import a.b.c as m`` binds ``m`` to a.b.c; ``import a.b.c`` binds ``a`` to a
                    bound[alias.asname or top] = alias.name if alias.asname else top
        elif isinstance(node, ast.ImportFrom):
            base = from_base(module, is_package, node)
            for alias in node.names:
                if f"{base}.{alias.name}" in known:
                    bound[alias.asname or alias.name] = f"{base}.{alias.name}"
    return bound


def private_imports(sources: Mapping[str, tuple[str, bool]]) -> list[str]:
    """``module:line ...`` for every private name of a package module that another package module takes: imported
    (``from guapo_robosuite.x import _name``, relative or not, anywhere in the file) or read as an attribute of an
    imported module (``x._name``, ``guapo_robosuite.x._name``)."""
    out = []
    for module, (src, is_pkg) in sources.items():
        tree = ast.parse(src)
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                base = from_base(module, is_pkg, node)
                if base.split(".")[0] not in PACKAGES:
                    continue
                out += [f"{module}:{node.lineno} imports {alias.name} from {base}" for alias in node.names
                        if is_private(alias.name) or any(map(is_private, base.split(".")))]
            elif isinstance(node, ast.Import):
                out += [f"{module}:{node.lineno} imports {alias.name}" for alias in node.names
                        if alias.name.split(".")[0] in PACKAGES and any(map(is_private, alias.name.split(".")))]
        bound = _bound_modules(tree, module, is_pkg, sources)
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Attribute) and is_private(node.attr)):
                continue
            chain, value = [], node.value
            while isinstance(value, ast.Attribute):
                chain.insert(0, value.attr)
                value = value.value
            if isinstance(value, ast.Name) and value.id in bound:
                owner = ".".join([bound[value.id], *chain])
                if owner in sources and owner != module:
                    out.append(f"{module}:{node.lineno} uses {node.attr} of {owner}")
    return out


#: The most lines a module of the package may have (one job per module; docs/design.md, "Architecture").
MAX_MODULE_LINES = 400
#: Modules allowed above :data:`MAX_MODULE_LINES`: none (a long module is split, not listed).
def long_modules(sources: Mapping[str, tuple[str, bool]]) -> list[str]:
    """``module: n lines`` for every module above :data:`MAX_MODULE_LINES`."""
    return [f"{name}: {n} lines" for name, (src, _) in sources.items() if (n := len(src.splitlines())) > MAX_MODULE_LINES]


SOURCES = module_sources()


# ------------------------------------------------------------------------------------------------
# the package
# ------------------------------------------------------------------------------------------------
def test_every_import_goes_down_the_layers() -> None:
    problems = layer_violations(SOURCES)
    assert not problems, "layering violations:\n" + "\n".join(problems)


def test_the_layers_import_each_other_without_a_cycle() -> None:
    cycles = layer_cycles(all_imports(SOURCES))
    assert not cycles, "import cycles between layers: " + "; ".join(" -> ".join(c) for c in cycles)


def test_the_top_level_folders_import_each_other_without_a_cycle() -> None:
    cycles = folder_cycles(all_imports(SOURCES))
    assert not cycles, "import cycles between top-level folders: " + "; ".join(" -> ".join(c) for c in cycles)


def test_no_folder_has_a_cycle_of_load_time_imports() -> None:
    cycles = runtime_cycles(SOURCES)
    assert not cycles, "load-time import cycles inside a folder: " + "; ".join(" -> ".join(c) for c in cycles)


def test_the_design_doc_states_the_layer_order_of_this_test() -> None:
    """docs/design.md's one-line chain names the layers of :data:`LAYERS`, in the same order."""
    text = (REPO / "docs" / "design.md").read_text(encoding="utf-8")
    chains = [line for line in text.splitlines() if line.startswith("`") and line.count(" → `") >= 3]
    assert len(chains) == 1, f"docs/design.md should hold one layer chain line (`a` → `b` → ...), found {chains}"
    named = re.findall(r"`([^`]+)`", chains[0])
    expected = [("guapo_robosuite (__init__)" if p == ROOT else p.removeprefix(ROOT + ".")) for p in LAYERS]
    assert named == expected, f"docs/design.md's chain {named} differs from LAYERS {expected}"


def test_no_module_takes_a_private_name_of_another() -> None:
    """A name with a leading underscore is its module's own: another module of the package neither imports it nor
    reads it off the module (a name two modules need is public, with a docstring, in the module that owns it)."""
    found = private_imports(SOURCES)
    assert not found, "private names used across modules:\n" + "\n".join(found)


def test_every_module_is_at_most_max_module_lines_long() -> None:
    found = long_modules(SOURCES)
    assert not found, f"modules above {MAX_MODULE_LINES} lines (split them, one job each): {found}"


def test_the_simulator_free_layers_import_no_simulator_in_their_sources() -> None:
    """errors, keys, config, seeding, geometry, io, models, controllers (but lean_osc) and perception's inference modules import
    neither robosuite nor MuJoCo: not at module level, not in a function, not under TYPE_CHECKING."""
    found = simulator_imports(SOURCES)
    assert not found, f"simulator imports in simulator-free modules: {found}"
    assert _simulator_free("guapo_robosuite.perception.learned") and _simulator_free("guapo_robosuite.controllers")
    assert not _simulator_free("guapo_robosuite.perception_training.learned")


#: Imports the named modules into a fresh interpreter whose ``guapo_robosuite`` is the bare package folder (its
#: ``__init__`` not run: it imports robosuite to register PegInHole) and prints the robosuite / MuJoCo modules loaded.
_BARE_IMPORT = """
import importlib, json, sys, types
package = types.ModuleType("guapo_robosuite")
package.__path__ = [sys.argv[1]]
sys.modules["guapo_robosuite"] = package
for name in sys.argv[2:]:
    importlib.import_module(name)
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in ("robosuite", "mujoco"))))
"""


def _loaded_simulator_modules(modules: list[str]) -> list[str]:
    path = os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env = {**os.environ, "PYTHONPATH": path}
    proc = subprocess.run([sys.executable, "-c", _BARE_IMPORT, str(REPO / ROOT), *modules], capture_output=True,
                          text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-4000:]
    loaded: list[str] = json.loads(proc.stdout.strip().splitlines()[-1])
    return loaded


def test_the_simulator_free_layers_load_no_simulator() -> None:
    """Importing every simulator-free module (and what it imports in turn) loads no robosuite or MuJoCo module;
    the same harness does see MuJoCo arrive with ``controllers.lean_osc``."""
    free = [m for m in SOURCES if _simulator_free(m)]
    assert "guapo_robosuite.perception.learned" in free and "guapo_robosuite.controllers.attractor" in free
    assert _loaded_simulator_modules(free) == []
    assert "mujoco" in _loaded_simulator_modules(["guapo_robosuite.controllers.lean_osc"])


# ------------------------------------------------------------------------------------------------
# the checker itself, on in-memory sources
# ------------------------------------------------------------------------------------------------
def _fake(modules: Mapping[str, str]) -> dict[str, tuple[str, bool]]:
    """The real package plus ``modules`` (name -> source; a name ending in ``.__init__`` is a package)."""
    out = dict(SOURCES)
    for name, src in modules.items():
        out[name.removesuffix(".__init__")] = (src, name.endswith(".__init__"))
    return out


@pytest.mark.parametrize("source", [
    "from guapo_robosuite.environments.peg_in_hole import PegInHole\n",
    "def f():\n    import guapo_robosuite.environments.peg_in_hole\n",
    "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from guapo_robosuite.environments import PegInHole\n",
    "from guapo_robosuite import training\n",
    "from .. import environments\n",
])
def test_the_checker_flags_an_import_from_a_higher_layer(source: str) -> None:
    problems = layer_violations(_fake({"guapo_robosuite.perception.fake": source}))
    assert len(problems) == 1 and problems[0].startswith("guapo_robosuite.perception.fake:"), problems
    assert "is above" in problems[0] and "'guapo_robosuite.perception'" in problems[0], problems


def test_the_checker_passes_imports_down_and_within_a_layer() -> None:
    source = ("from guapo_robosuite.geometry.regions import BoxRegion\nfrom guapo_robosuite.perception import camera\n"
              "from . import cuboid\nimport numpy\n")
    assert layer_violations(_fake({"guapo_robosuite.perception.fake": source})) == []
    imports = imports_of("guapo_robosuite.perception.fake", source, False, SOURCES)
    assert [i.target for i in imports] == ["guapo_robosuite.geometry.regions", "guapo_robosuite.perception.camera",
                                           "guapo_robosuite.perception.cuboid"]


def test_the_checker_flags_missing_modules_and_modules_without_a_layer() -> None:
    problems = layer_violations(_fake({"guapo_robosuite.sac.fake": "from guapo_robosuite.learning.vae import X\n",
                                       "guapo_robosuite.newpart.__init__": ""}))
    assert problems == [
        "guapo_robosuite.newpart belongs to no layer: add it to LAYERS (tests/test_architecture.py) and docs/design.md",
        "guapo_robosuite.sac.fake:1 imports guapo_robosuite.learning.vae, which is no module of the package",
    ]


def test_the_checker_finds_a_cycle_between_layers() -> None:
    imports = [Import("guapo_robosuite.sac.replay", "guapo_robosuite.guapo.wrapper", 1),
               Import("guapo_robosuite.guapo.wrapper", "guapo_robosuite.training", 2),
               Import("guapo_robosuite.training", "guapo_robosuite.sac.replay", 3),
               Import("guapo_robosuite.training", "guapo_robosuite.errors", 4)]
    assert layer_cycles(imports) == [["guapo_robosuite.guapo", "guapo_robosuite.training", "guapo_robosuite.sac",
                                      "guapo_robosuite.guapo"]]
    assert layer_cycles(imports[:2] + imports[3:]) == []


def test_the_cycle_checkers_flag_a_folder_cycle_and_a_load_time_cycle() -> None:
    sources = {name: (src, False) for name, src in {
        "guapo_robosuite.perception.a": "def f():\n    from guapo_robosuite.environments.b import x\n",
        "guapo_robosuite.environments.b": "from guapo_robosuite.perception.a import f\n",
        "guapo_robosuite.experiments.c": "from guapo_robosuite.experiments.d import y\n",
        "guapo_robosuite.experiments.d": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                                         "    from guapo_robosuite.experiments.c import z\n"
                                         "def g():\n    from guapo_robosuite.experiments.c import z\n",
        "guapo_robosuite.experiments.e": "try:\n    from guapo_robosuite.experiments.f import y\nexcept ImportError:\n"
                                         "    pass\n",
        "guapo_robosuite.experiments.f": "from guapo_robosuite.experiments.e import z\n",
    }.items()}
    assert folder_cycles(all_imports(sources)) == [
        ["guapo_robosuite.environments", "guapo_robosuite.perception", "guapo_robosuite.environments"]]
    assert runtime_cycles(sources) == [
        ["guapo_robosuite.experiments.e", "guapo_robosuite.experiments.f", "guapo_robosuite.experiments.e"]]


def test_the_checker_flags_a_simulator_import_in_a_simulator_free_module() -> None:
    sources = _fake({"guapo_robosuite.perception.fake": "def f():\n    import mujoco\n",
                     "guapo_robosuite.perception_training.fake": "import robosuite\n"})
    assert simulator_imports(sources) == ["guapo_robosuite.perception.fake:2 imports mujoco"]


@pytest.mark.parametrize("source", [
    "from guapo_robosuite.perception.learned import _state_hash\n",
    "from .learned import BeliefNet, _state_hash\n",
    "def f():\n    from guapo_robosuite.perception.learned import _state_hash\n",
    "from guapo_robosuite.perception import learned\nx = learned._state_hash\n",
    "import guapo_robosuite.perception.learned as learned_module\nx = learned_module._state_hash({})\n",
    "import guapo_robosuite.perception.learned\nx = guapo_robosuite.perception.learned._state_hash\n",
    "from guapo_robosuite.perception._hidden import thing\n",
])
def test_the_checker_flags_a_private_name_taken_from_another_module(source: str) -> None:
    found = private_imports(_fake({"guapo_robosuite.perception.fake": source}))
    assert len(found) == 1 and found[0].startswith("guapo_robosuite.perception.fake:"), found


def test_the_checker_passes_public_names_dunders_and_private_attributes_of_objects() -> None:
    source = ("from __future__ import annotations\nimport numpy as _np\nfrom guapo_robosuite import __version__\n"
              "from guapo_robosuite.vae.data import to_input as _to_input\n"
              "from guapo_robosuite.perception import learned\n"
              "def f(env):\n    return env._lean_osc, learned.to_input, _np._NoValue\n")
    assert private_imports(_fake({"guapo_robosuite.perception.fake": source})) == []


def test_the_checker_flags_a_long_module() -> None:
    sources = _fake({"guapo_robosuite.perception.fake": "x = 1\n" * (MAX_MODULE_LINES + 1),
                     "guapo_robosuite.perception.short": "x = 1\n" * MAX_MODULE_LINES})
    assert "guapo_robosuite.perception.fake: 401 lines" in long_modules(sources)
    assert not any(m.startswith("guapo_robosuite.perception.short") for m in long_modules(sources))


def test_a_lazy_package_exports_its_names_and_refuses_others() -> None:
    """``training``, ``vae`` and ``experiments.study`` re-export their modules' names on first use
    (:mod:`guapo_robosuite.lazy`): each name is its module's object, listed in ``__all__``; an unknown name is an
    AttributeError naming it."""
    import importlib

    for name in ("guapo_robosuite.training", "guapo_robosuite.vae", "guapo_robosuite.experiments.study"):
        package = importlib.import_module(name)
        for export in package.__all__:
            value = getattr(package, export)
            assert getattr(package, export) is value and vars(package)[export] is value, (name, export)
        with pytest.raises(AttributeError, match=f"{name}.*no_such_name"):
            package.no_such_name  # noqa: B018
