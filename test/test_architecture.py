"""Architecture: the core's layers (docs/design.md) are its subpackages, and data flows one
way between them. Read from the import statements of every module (no import is executed).

- A module's layer is its package: ``srms_core/<layer>/<module>.py``.
- A module imports its own layer and the layers below it, never one above.
- No import cycle, between the layers or inside one.
- No private name of another module is imported.
- No import inside a function or class, except of an optional dependency or of a module that
  :data:`DEFERRED` names with the measured reason; lazy public names go through
  ``srms_core.exports`` (each package's ``PUBLIC`` table) instead.
"""
import ast
import graphlib
import importlib
import pathlib
import subprocess
import sys

import pytest

CORE = pathlib.Path(__file__).parents[1] / "srms_core"

#: the layers, bottom to top (docs/design.md); ``exports`` is the lazy-name helper, ``__init__`` the
#: package facade (its names load lazily, so it imports nothing above)
LAYERS = ["exports", "__init__", "model", "exact", "modes", "reduced", "sim", "shaping", "studies", "api", "cli", "__main__"]
LEVEL = {name: i for i, name in enumerate(LAYERS)}
#: optional dependencies (setup.py extras): imported where they are used
OPTIONAL = {"numba", "matplotlib", "distributed", "dask", "sympy"}
#: non-optional modules imported inside the one function that needs them, with the reason
DEFERRED = {
    "scipy.optimize": "0.18 s of start-up; only a root that needs bracketing refinement uses it",
    "scipy.integrate": "0.33 s of start-up; only the simulator's reference method uses it",
}


def _modules():
    """(dotted name, path, parsed tree) of every module of srms_core."""
    for path in sorted(CORE.rglob("*.py")):
        parts = ("srms_core",) + path.relative_to(CORE).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield ".".join(parts), path, ast.parse(path.read_text(), filename=str(path))


MODULES = {name: (path, tree) for name, path, tree in _modules()}


def layer(module: str) -> str:
    parts = module.split(".")
    return "__init__" if len(parts) == 1 else parts[1]


def _targets(module, path, node):
    """(imported srms_core module, names taken) of one import statement."""
    if isinstance(node, ast.Import):
        for a in node.names:
            if a.name.split(".")[0] == "srms_core":
                yield a.name, []
        return
    if node.level:
        package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
        base = package[: len(package) - (node.level - 1)] + (node.module.split(".") if node.module else [])
    elif node.module and node.module.split(".")[0] == "srms_core":
        base = node.module.split(".")
    else:
        return
    base = ".".join(base)
    names = [a.name for a in node.names]
    submodules = [n for n in names if f"{base}.{n}" in MODULES]
    if submodules:                                           # from package import module
        for n in submodules:
            yield f"{base}.{n}", []
    if len(submodules) < len(names):
        yield base, [n for n in names if n not in submodules]


def _imports(module, path, tree, *, nested):
    """Import statements of a module: at module level (nested False) or inside a def/class."""
    inner = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))
             for n in ast.walk(f) if n is not f}
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)) and (id(node) in inner) == nested:
            yield node


def test_every_module_lies_in_a_layer():
    stray = sorted(m for m in MODULES if layer(m) not in LEVEL)
    assert not stray, f"modules outside the layers of docs/design.md: {stray}"
    assert set(LAYERS) == {layer(m) for m in MODULES}, "a layer of LAYERS has no module"


@pytest.mark.parametrize("below", LAYERS)
def test_imports_flow_down_the_layers(below):
    upward = []
    for module, (path, tree) in MODULES.items():
        if layer(module) != below:
            continue
        for node in _imports(module, path, tree, nested=False):
            for target, _ in _targets(module, path, node):
                if target in MODULES and LEVEL[layer(target)] > LEVEL[below]:
                    upward.append(f"{module} imports {target}")
    assert not upward, upward


def _graph():
    graph = {m: set() for m in MODULES}
    for module, (path, tree) in MODULES.items():
        for node in _imports(module, path, tree, nested=False):
            for target, _ in _targets(module, path, node):
                # importing a module runs its packages' __init__ too
                parts = target.split(".")
                for k in range(2, len(parts) + 1):
                    if ".".join(parts[:k]) in MODULES and ".".join(parts[:k]) != module:
                        graph[module].add(".".join(parts[:k]))
    return graph


def test_no_import_cycles():
    try:
        order = list(graphlib.TopologicalSorter(_graph()).static_order())
    except graphlib.CycleError as e:
        pytest.fail(f"import cycle: {' -> '.join(e.args[1])}")
    assert set(order) == set(MODULES)


def test_the_cycle_check_sees_a_cycle():
    graph = _graph()
    graph["srms_core.model.geometry"].add("srms_core.sim.simulator")   # planted: model imports sim
    with pytest.raises(graphlib.CycleError):
        list(graphlib.TopologicalSorter(graph).static_order())


def test_no_private_names_imported_across_modules():
    private = [f"{module} imports {target}.{n}" for module, (path, tree) in MODULES.items()
               for nested in (False, True) for node in _imports(module, path, tree, nested=nested)
               for target, names in _targets(module, path, node) for n in names
               if n.startswith("_") and not n.startswith("__") and target != module]
    assert not private, private


def test_imports_inside_functions_are_optional_or_deferred_dependencies():
    found = []
    for module, (path, tree) in MODULES.items():
        for node in _imports(module, path, tree, nested=True):
            names = [node.module or ""] if isinstance(node, ast.ImportFrom) else [a.name for a in node.names]
            for name in names:
                if getattr(node, "level", 0) or (name.split(".")[0] not in OPTIONAL and name not in DEFERRED):
                    found.append(f"{module}:{node.lineno} imports {name}")
    assert not found, found


def test_every_package_names_its_public_objects():
    """Each layer's PUBLIC table names objects of each submodule's __all__, resolved lazily."""
    for module, (path, _) in MODULES.items():
        if path.name != "__init__.py" or module == "srms_core":
            continue
        package = importlib.import_module(module)
        assert package.PUBLIC, module
        for sub, names in package.PUBLIC.items():
            m = importlib.import_module(f"{module}.{sub}")
            assert set(names) <= set(m.__all__), (module, sub)
            assert all(getattr(package, n) is getattr(m, n) for n in names), (module, sub)


def test_importing_the_api_loads_no_subject():
    """srms_core.api and srms_core.cli import none of the solvers: numpy's, scipy's, numba's and
    the simulator load when a command first uses them, so that bad input is answered at once."""
    code = ("import sys, srms_core.api, srms_core.cli.commands; "
            "print(sorted(m for m in ('scipy', 'numba', 'srms_core.sim.simulator', 'srms_core.exact.eigen')"
            " if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "[]", out.stdout
