"""The package's imports follow the one-way data flow of ``docs/architecture.md``.

Every module of ``trackcore`` is read as text (its AST: imports at the top and inside
functions alike, so a lazy import cannot hide a backward one) and every import of another
trackcore module is checked against :data:`LAYERS`: a module may import only modules of
a lower layer.  A module missing from the layers, an import against the flow, and an
import cycle each fail the test.
"""
from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "trackcore"

#: The layers, lowest first (the list in docs/architecture.md).  Names are relative to
#: ``trackcore``; "" is the package itself (its facade may import anything).
LAYERS: list[tuple[str, ...]] = [
    ("_version", "user_cache"),
    ("parameters",),
    ("floquet",),
    ("linalg", "elements", "brick", "analytical"),
    ("system",),
    ("models",),
    ("models.rail",),
    ("track_ends", "end_networks"),
    ("models.two_dof", "models.fe2d", "models.fe3d"),
    ("models.ballast",),
    ("reduction.basis", "reduction.substructure"),
    ("reduction.krylov", "reduction.arnoldi", "reduction.cache"),
    ("reduction",),
    ("statespace",),
    ("timestepping", "identification"),
    ("registry",),
    ("interaction._checks",),
    ("interaction.contact", "interaction.vehicle", "interaction.irregularity", "interaction.result"),
    ("interaction.stepper",),
    ("interaction.track",),
    ("interaction.solver",),
    ("interaction",),
    ("fmi.variables", "fmu_host", "studies.common"),
    ("fmi.slave", "studies.table3", "studies.table4", "studies.figure5", "studies.two_dof_mass",
     "studies.figure6", "studies.impact_models"),
    ("fmi.wheel",),
    ("fmi", "studies.figure7", "studies.figure9"),
    ("studies.figure8",),
    ("studies",),
    ("export.modal", "export.build", "export.binaries", "export.description"),
    ("export.codegen",),
    ("export.fmu",),
    ("export.wheel",),
    ("export.model",),
    ("export",),
    ("fmu_validation",),
    ("cli",),
    ("__main__",),
    ("",),
]


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _resolve(name: str, modules: dict) -> str | None:
    """The trackcore module (relative name) an absolute dotted ``name`` refers to."""
    if name != "trackcore" and not name.startswith("trackcore."):
        return None
    rel = name[len("trackcore."):] if name != "trackcore" else ""
    while rel and rel not in modules:
        rel = rel.rpartition(".")[0]
    return rel


def _imports(module: str, path: Path, modules: dict) -> set[str]:
    """The trackcore modules ``module`` imports (anywhere in the file)."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [_resolve(a.name, modules) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".") if package else []
                base = base[:len(base) - (node.level - 1)]
                root = ".".join(["trackcore"] + base + ([node.module] if node.module else []))
            else:
                root = node.module or ""
            # "from . import registry" imports a module; "from .system import X" imports system
            targets = []
            for alias in node.names:
                sub = _resolve(f"{root}.{alias.name}", modules)
                exact = sub is not None and f"trackcore.{sub}".rstrip(".") == f"{root}.{alias.name}"
                targets.append(sub if exact else _resolve(root, modules))
        else:
            continue
        found.update(t for t in targets if t is not None and t != module)
    return found


def test_every_module_has_a_layer():
    listed = {m for layer in LAYERS for m in layer}
    missing = sorted(set(_modules()) - listed)
    assert not missing, f"modules missing from LAYERS (and docs/architecture.md): {missing}"


def test_imports_follow_the_flow():
    modules = _modules()
    rank = {m: i for i, layer in enumerate(LAYERS) for m in layer}
    bad = []
    for module, path in sorted(modules.items()):
        if module == "":
            continue
        for target in sorted(_imports(module, path, modules)):
            if rank.get(target, len(LAYERS)) >= rank.get(module, -1):
                bad.append(f"{module} imports {target or 'trackcore'}")
    assert not bad, "imports against the flow:\n" + "\n".join(bad)


def test_no_import_cycle():
    modules = _modules()
    graph = {m: _imports(m, p, modules) for m, p in modules.items() if m != ""}
    state: dict[str, int] = {}

    def visit(m, stack):
        state[m] = 1
        for t in graph.get(m, ()):
            if state.get(t) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack + [m, t]))
            if not state.get(t):
                visit(t, stack + [m])
        state[m] = 2

    for m in graph:
        if not state.get(m):
            visit(m, [])


def test_the_checker_sees_a_backward_and_a_lazy_import(tmp_path):
    """The checker itself: a lazy import inside a function is found, and resolved to
    the module it names (reference: the two lines written here)."""
    modules = {"": tmp_path / "__init__.py", "system": tmp_path / "system.py",
               "reduction": tmp_path / "reduction" / "__init__.py", "reduction.krylov": tmp_path / "reduction" / "krylov.py"}
    modules["system"].write_text("def f():\n    from .reduction import krylov\n    from . import parameters\n")
    assert _imports("system", modules["system"], modules) == {"reduction.krylov", ""}
