"""Architecture: the core's layers (docs/design.md) and the one-way flow of data between
them, read from the import statements of every module (no import is executed).

A module may import its own layer and the layers below it, never one above; every module
of srms_core has a layer; no module imports a private name of another module."""
import ast
import pathlib

import pytest

CORE = pathlib.Path(__file__).parents[1] / "srms_core"

#: docs/design.md, bottom to top
LAYERS = {
    "model data": ["yaml_safe", "validation", "param_schema", "node_params", "params", "paper_data", "geometry",
                   "cases"],
    "exact modal analysis": ["beam", "members", "assembly", "certify", "paper_equations", "paper_model", "eigen",
                             "batch_model", "batch", "spectra"],
    "modes and fits": ["modes", "mode_basis", "link_basis"],
    "reduced dynamics": ["shape_integrals", "inertia_expansion", "chain_kinematics", "reduced_model", "kernels",
                         "inputs", "joints"],
    "simulation": ["integrators", "fast_step", "equations", "error_modes", "sim_state", "statics", "sim_inputs",
                   "stepping",
                   "reference_method", "readout", "engine", "simulate", "outline"],
    "studies": ["measurements", "fit_parameters", "calibrate", "study_table", "study", "sweep", "distributed",
                "uncertainty"],
    "API and presentation": ["api", "report", "figures", "urdf", "cli", "__main__", "__init__"],
}
LEVEL = {m: i for i, mods in enumerate(LAYERS.values()) for m in mods}


def _modules():
    """(top-level name in srms_core, path, parsed tree) of every module."""
    for path in sorted(CORE.rglob("*.py")):
        rel = path.relative_to(CORE).with_suffix("")
        yield rel.parts[0], rel, ast.parse(path.read_text(), filename=str(path))


def _imports(rel, tree):
    """(imported srms_core top-level module, the names taken) of every import in tree."""
    package = list(rel.parts[:-1])
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "srms_core" and len(parts) > 1:
                    yield parts[1], []
            continue
        if not isinstance(node, ast.ImportFrom):
            continue
        if node.level:
            parts = package[: len(package) - (node.level - 1)] + (node.module.split(".") if node.module else [])
        elif node.module and node.module.split(".")[0] == "srms_core":
            parts = node.module.split(".")[1:]
        else:
            continue
        names = [a.name for a in node.names]
        if parts:
            yield parts[0], names
        else:                                                # from . import x, y
            for n in names:
                yield n, []


def test_every_module_has_a_layer():
    missing = sorted({top for top, _, _ in _modules()} - set(LEVEL))
    assert not missing, f"modules without a layer in docs/design.md and LAYERS: {missing}"


@pytest.mark.parametrize("layer", list(LAYERS))
def test_imports_flow_down_the_layers(layer):
    upward = []
    for top, rel, tree in _modules():
        if top not in LAYERS[layer]:
            continue
        for target, _ in _imports(rel, tree):
            if target in LEVEL and LEVEL[target] > LEVEL[top]:
                upward.append(f"{'/'.join(rel.parts)} imports {target} ({list(LAYERS)[LEVEL[target]]})")
    assert not upward, upward


def test_no_private_names_imported_across_modules():
    private = [f"{'/'.join(rel.parts)} imports {target}.{n}" for top, rel, tree in _modules()
               for target, names in _imports(rel, tree) for n in names
               if n.startswith("_") and not n.startswith("__") and target != top]
    assert not private, private


def test_the_api_loads_its_subjects_on_first_use():
    """srms_core.api imports only its modal subject; the lazy names are exactly each subject
    module's __all__, and importing the package pulls in neither numba nor the simulator."""
    import importlib
    import subprocess
    import sys
    import srms_core.api as api
    for module, names in api.LAZY.items():
        assert tuple(importlib.import_module(f"srms_core.api.{module}").__all__) == names, module
        assert all(getattr(api, n) is getattr(importlib.import_module(f"srms_core.api.{module}"), n) for n in names)
    code = "import sys, srms_core.api; print(sorted(m for m in ('numba', 'srms_core.engine') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "[]", out.stdout
