"""The package layout: one subpackage per stage of the data's path, imports running one way.

Every import in drillscope (at module level, inside functions and under ``TYPE_CHECKING``)
is resolved and checked against the stated direction: the command line imports the
pipeline, the pipeline the viewer and the report, they the detector, the detector the
estimator and the simulator (siblings that never import each other), those the string,
the string the log (``io``), and every stage the root's shared tools (``errors``,
``_numba``, ``tomlio``). Format plugins import only ``io`` and the shared tools.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "drillscope"

#: Stage of each top-level name of the package; a stage imports only lower ones.
RANK = {"errors": 0, "_numba": 0, "tomlio": 0, "io": 1, "string": 2, "estimation": 3, "sim": 3, "detect": 4,
        "report": 5, "viewer": 6, "pipeline": 7, "cli": 8}
#: The package root: ``__version__`` and the lazy public API (import_module by name, not an import).
ROOT_MODULE = "drillscope"


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(text: str, name: str, is_package: bool) -> list[tuple[int, str]]:
    """(line, absolute module) of every import in the source ``text`` of module ``name``."""
    package = name if is_package else name.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Import):
            found.extend((node.lineno, a.name) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module == ROOT_MODULE:  # from drillscope import x: x may be a module or a subpackage
                found.extend((node.lineno, f"{module}.{a.name}" if (PKG / a.name).is_dir()
                              or (PKG / f"{a.name}.py").exists() else module) for a in node.names)
            else:
                found.append((node.lineno, module))
    return found


def _stage(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != ROOT_MODULE:
        return None
    return parts[1] if len(parts) > 1 else ROOT_MODULE


def _violations(path: Path, allowed, text: str | None = None) -> list[str]:  # type: ignore[no-untyped-def]
    out = []
    source = path.read_text(encoding="utf-8") if text is None else text
    for line, module in _imports(source, _module_name(path), path.name == "__init__.py"):
        target = _stage(module)
        if target is None or target == ROOT_MODULE and module == ROOT_MODULE:
            continue
        if target not in RANK and target not in ("__version__",):
            if (PKG / f"{target}.py").exists() or (PKG / target).is_dir():
                out.append(f"{path.relative_to(ROOT)}:{line} imports {module}, which is in no stage")
            continue
        if not allowed(target):
            out.append(f"{path.relative_to(ROOT)}:{line} imports {module} against the stated direction")
    return out


PACKAGE_FILES = sorted(PKG.rglob("*.py"))


def test_every_module_sits_in_a_stage():
    loose = [p.name for p in PKG.glob("*.py") if p.stem not in RANK and p.name != "__init__.py"]
    assert not loose, f"modules outside the stage folders: {loose}"
    for stage in RANK:
        if not (PKG / f"{stage}.py").exists():
            init = PKG / stage / "__init__.py"
            assert init.exists(), f"drillscope/{stage}/ has no __init__.py"
            doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))) or ""
            assert "Imports:" in doc or stage == "cli", f"drillscope/{stage}/__init__.py does not say what it may import"


@pytest.mark.parametrize("path", PACKAGE_FILES, ids=lambda p: str(p.relative_to(PKG)))
def test_imports_run_one_way(path):
    own = _stage(_module_name(path))
    if own == ROOT_MODULE:  # drillscope/__init__.py: the lazy public API
        return
    rank = RANK[own]

    def allowed(target: str) -> bool:
        if target == own or RANK[target] == rank == 0:  # the shared tools use each other
            return True
        if {own, target} == {"estimation", "sim"}:  # siblings
            return False
        return RANK[target] < rank

    assert not _violations(path, allowed)


@pytest.mark.parametrize("path", sorted((ROOT / "plugins").rglob("*.py")), ids=lambda p: str(p.relative_to(ROOT)))
def test_plugins_import_only_the_log_stage(path):
    assert not _violations(path, lambda target: RANK[target] <= RANK["io"])


def test_the_checker_catches_an_import_against_the_direction():
    """The rule is not vacuous: an estimator module importing the simulator, or the report
    importing the pipeline, is caught (source text checked as if it stood in the package)."""
    probe = PKG / "estimation" / "probe.py"
    text = "from ..sim.scenario import load_preset\nfrom ..io.log import Log\n\n\ndef f():\n    from ..pipeline import fleet\n"
    found = _violations(probe, lambda target: target == "estimation" or (target != "sim" and RANK[target] < 3), text)
    assert len(found) == 2 and "drillscope.sim.scenario" in found[0] and "drillscope.pipeline" in found[1]
