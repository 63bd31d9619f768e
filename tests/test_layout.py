"""The package layout: one subpackage per stage of the data's path, imports running one way.

Every import in drillscope (at module level, inside functions and under ``TYPE_CHECKING``)
is resolved and checked against the stated direction: the command line imports the
pipeline, the pipeline the viewer and the report, they the detector, the detector the
estimator and the simulator (siblings that never import each other), those the string,
the string the log (``io``), and every stage the root's shared tools (``errors``,
``_numba``, ``tomlio``). Format plugins import only ``io`` and the shared tools. No module
takes an underscore (private) name of another subpackage: where others need a name, the
stage makes it public.

An import is any of:

* ``import a.b`` and ``from a import b`` (absolute or relative), a name taken from the
  package root resolved through the root's lazy public API (``from drillscope import
  estimate`` is an import of ``drillscope.estimation.estimator``);
* an attribute reached through an imported module (``import drillscope`` then
  ``drillscope.simulate``, or ``from ..sim import sweep`` then ``sweep._FRICTION``), also by
  ``getattr(module, "name")``;
* ``importlib.import_module`` (and ``__import__``) of a literal name, relative ones resolved
  against their literal package, ``__name__`` or ``__package__``;
* an entry of a lazy ``__getattr__`` table (a module-level ``{name: module}`` dict that an
  ``import_module`` call looks up), and a ``"package.module:name"`` string (a kernel list
  resolved by ``import_module`` at run time).

The checker runs on any copy of the tree (:func:`violations`); the tests at the end plant
each kind of violation into a temporary copy and require the real rule to catch it.
"""

from __future__ import annotations

import ast
import functools
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "drillscope"

#: Stage of each top-level name of the package; a stage imports only lower ones.
RANK = {"errors": 0, "_numba": 0, "tomlio": 0, "io": 1, "string": 2, "estimation": 3, "sim": 3, "detect": 4,
        "report": 5, "viewer": 6, "pipeline": 7, "cli": 8}
#: The package root: ``__version__`` and the lazy public API, which may name every stage.
ROOT_MODULE = "drillscope"
#: The "stage" of a format plugin (outside the package).
PLUGIN = "plugin"
_IMPORTERS = {"import_module", "__import__"}
_KERNEL_STRING = re.compile(r"(drillscope(?:\.[A-Za-z_]\w*)+):([A-Za-z_]\w*)")


def allowed(own: str, target: str) -> bool:
    """Whether a module of stage ``own`` may import one of stage ``target``: the stated direction."""
    if own == PLUGIN:
        return RANK[target] <= RANK["io"]
    if own == ROOT_MODULE:  # drillscope/__init__.py: the lazy public API
        return True
    if target == own or RANK[target] == RANK[own] == 0:  # the shared tools use each other
        return True
    if {own, target} == {"estimation", "sim"}:  # siblings
        return False
    return RANK[target] < RANK[own]


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


@dataclass(frozen=True)
class Ref:
    """One import: at ``line``, the module ``module`` or, with ``name``, that name from it."""

    line: int
    module: str
    name: str | None = None


class Tree:
    """A checkout (or a copy of one): ``root/drillscope`` and ``root/plugins``."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.pkg = root / ROOT_MODULE
        self._tables: dict[str, dict[str, str]] = {}

    def module_name(self, path: Path) -> str:
        base = self.root / "plugins" if path.is_relative_to(self.root / "plugins") else self.root
        parts = path.relative_to(base).with_suffix("").parts
        return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)

    def file_of(self, module: str) -> Path | None:
        """The source file of a drillscope module or package, or None."""
        parts = module.split(".")
        if parts[0] != ROOT_MODULE:
            return None
        base = self.root.joinpath(*parts)
        for candidate in (base / "__init__.py", base.with_suffix(".py")):
            if candidate.exists():
                return candidate
        return None

    def is_module(self, module: str) -> bool:
        return self.file_of(module) is not None

    def lazy_table(self, package: str) -> dict[str, str]:
        """``{name: absolute module}`` of the lazy ``__getattr__`` tables of ``package``."""
        if package not in self._tables:
            self._tables[package] = {}
            path = self.file_of(package)
            if path is not None and path.name == "__init__.py":
                for _, name, module in _table_entries(path.read_text(encoding="utf-8"), package):
                    self._tables[package][name] = module
        return self._tables[package]

    def resolve_member(self, module: str, name: str) -> Ref:
        """``name`` taken from ``module``: a submodule, a lazy name resolved to its module, or a name."""
        if self.is_module(f"{module}.{name}"):
            return Ref(0, f"{module}.{name}")
        target = self.lazy_table(module).get(name)
        return Ref(0, target if target else module, name)


def _absolute(module: str, level: int, package: str) -> str:
    if not level:
        return module
    base = package.split(".")[: len(package.split(".")) - level + 1]
    return ".".join(base + ([module] if module else []))


def _relative_name(name: str, package: str) -> str:
    """An ``import_module`` name (``.x``, ``..x``) made absolute against ``package``."""
    level = len(name) - len(name.lstrip("."))
    return _absolute(name[level:], level, package) if level else name


@functools.lru_cache(maxsize=None)
def _parsed(text: str) -> tuple[ast.Module, tuple[ast.AST, ...]]:
    """The syntax tree of a source and all its nodes (parsed once per text: the copies share it)."""
    tree = ast.parse(text)
    return tree, tuple(ast.walk(tree))


def _table_entries(text: str, package: str) -> list[tuple[int, str, str]]:
    """(line, name, absolute module) of each entry of the module's lazy import tables: a
    module-level dict of strings that an ``import_module`` call subscripts."""
    tree, nodes = _parsed(text)
    looked_up = set()
    for node in nodes:
        if isinstance(node, ast.Call) and _call_name(node) in _IMPORTERS and node.args:
            for sub in ast.walk(node):
                if isinstance(sub, ast.Subscript) and isinstance(sub.value, ast.Name):
                    prefix = node.args[0].values[0] if isinstance(node.args[0], ast.JoinedStr) and node.args[0].values \
                        else None
                    dots = prefix.value if isinstance(prefix, ast.Constant) and isinstance(prefix.value, str) else ""
                    looked_up.add((sub.value.id, dots))
    entries = []
    for node in tree.body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and isinstance(node.value, ast.Dict):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                for table, dots in looked_up:
                    if isinstance(target, ast.Name) and target.id == table:
                        for key, value in zip(node.value.keys, node.value.values):
                            if isinstance(key, ast.Constant) and isinstance(value, ast.Constant) \
                                    and isinstance(value.value, str):
                                entries.append((key.lineno, key.value, _relative_name(dots + value.value, package)))
    return entries


def _call_name(node: ast.Call) -> str | None:
    func = node.func
    return func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else None


def imports(tree: Tree, path: Path, text: str | None = None) -> list[Ref]:
    """Every import (:class:`Ref`) in the source of ``path`` (or ``text`` as if it stood there)."""
    name = tree.module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    text = path.read_text(encoding="utf-8") if text is None else text
    _, nodes = _parsed(text)
    found: list[Ref] = []
    bound: dict[str, str] = {}  # local name -> the drillscope module it names

    def add(line: int, ref: Ref) -> None:
        found.append(Ref(line, ref.module, ref.name))

    for node in nodes:
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(node.lineno, Ref(0, alias.name))
                if alias.asname:
                    bound[alias.asname] = alias.name
                else:
                    bound[alias.name.split(".")[0]] = alias.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom):
            module = _absolute(node.module or "", node.level, package)
            for alias in node.names:
                if alias.name == "*" or module.split(".")[0] != ROOT_MODULE:
                    add(node.lineno, Ref(0, module))
                    continue
                ref = tree.resolve_member(module, alias.name)
                add(node.lineno, ref)
                if ref.name is None:
                    bound[alias.asname or alias.name] = ref.module
        elif isinstance(node, ast.Call) and _call_name(node) in _IMPORTERS and node.args:
            first = node.args[0]
            if isinstance(first, ast.Constant) and isinstance(first.value, str):
                anchor = node.args[1] if len(node.args) > 1 else next(
                    (k.value for k in node.keywords if k.arg == "package"), None)
                base = anchor.value if isinstance(anchor, ast.Constant) and isinstance(anchor.value, str) else \
                    name if isinstance(anchor, ast.Name) and anchor.id == "__name__" else package
                add(node.lineno, Ref(0, _relative_name(first.value, base)))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            if match := _KERNEL_STRING.fullmatch(node.value):
                add(node.lineno, tree.resolve_member(*match.groups()))
    for line, key, module in _table_entries(text, package):
        add(line, Ref(0, module, key))

    resolved: dict[int, str | None] = {}

    def module_of(node: ast.expr) -> str | None:
        """The drillscope module the expression names, recording the names reached through one."""
        if id(node) in resolved:
            return resolved[id(node)]
        result = None
        if isinstance(node, ast.Name):
            result = bound.get(node.id)
        elif isinstance(node, ast.Attribute) or (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                                                 and node.func.id == "getattr" and len(node.args) >= 2
                                                 and isinstance(node.args[1], ast.Constant)
                                                 and isinstance(node.args[1].value, str)):
            base, attr = (node.value, node.attr) if isinstance(node, ast.Attribute) else \
                (node.args[0], node.args[1].value)  # type: ignore[union-attr]
            module = module_of(base)
            if module is not None:
                ref = tree.resolve_member(module, attr)
                add(node.lineno, ref)
                result = ref.module if ref.name is None else None
        resolved[id(node)] = result
        return result

    for node in nodes:
        if isinstance(node, (ast.Attribute, ast.Call)):
            module_of(node)
    return found


def _stage(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != ROOT_MODULE:
        return None
    return parts[1] if len(parts) > 1 else ROOT_MODULE


def _own_stage(tree: Tree, path: Path) -> str:
    if path.is_relative_to(tree.root / "plugins"):
        return PLUGIN
    stage = _stage(tree.module_name(path))
    assert stage is not None
    return stage


def direction_violations(tree: Tree, path: Path, refs: list[Ref] | None = None) -> list[str]:
    """The imports of ``path`` against the stated direction (:func:`allowed`), or of a name in no stage."""
    own = _own_stage(tree, path)
    out = []
    where = path.relative_to(tree.root)
    for ref in imports(tree, path) if refs is None else refs:
        target = _stage(ref.module)
        if target is None or target == ROOT_MODULE or target == "__version__":
            continue
        what = ref.module + (f" ({ref.name})" if ref.name else "")
        if target not in RANK:
            if tree.is_module(f"{ROOT_MODULE}.{target}"):
                out.append(f"{where}:{ref.line} imports {what}, which is in no stage")
            continue
        if own not in RANK and own not in (PLUGIN, ROOT_MODULE):
            out.append(f"{where}:{ref.line}: the module itself is in no stage")
        elif not allowed(own, target):
            out.append(f"{where}:{ref.line} imports {what} against the stated direction")
    return out


def private_violations(tree: Tree, path: Path, refs: list[Ref] | None = None) -> list[str]:
    """The underscore names ``path`` takes from another subpackage (a private module of one included)."""
    own = _own_stage(tree, path)
    out = []
    where = path.relative_to(tree.root)
    for ref in imports(tree, path) if refs is None else refs:
        target = _stage(ref.module)
        if target is None or target == own:
            continue
        inner = ref.module.split(".")[2:]  # below the stage: drillscope._numba is a stage, not a private module
        private = [part for part in inner if _is_private(part)]
        if ref.name is not None and _is_private(ref.name):
            private.append(ref.name)
        for name in private:
            out.append(f"{where}:{ref.line} takes {name} from {ref.module}, a private name of another subpackage")
    return out


def source_files(root: Path) -> list[Path]:
    return sorted((root / ROOT_MODULE).rglob("*.py")) + sorted((root / "plugins").rglob("*.py"))


def violations(root: Path) -> list[str]:
    """Every violation of the layout in the checkout at ``root``: direction and private names."""
    tree = Tree(root)
    out = []
    for path in source_files(root):
        refs = imports(tree, path)
        out += direction_violations(tree, path, refs) + private_violations(tree, path, refs)
    return out


REAL = Tree(ROOT)
PACKAGE_FILES = sorted(PKG.rglob("*.py"))
PLUGIN_FILES = sorted((ROOT / "plugins").rglob("*.py"))


def test_every_module_sits_in_a_stage():
    loose = [p.name for p in PKG.glob("*.py") if p.stem not in RANK and p.name != "__init__.py"]
    assert not loose, f"modules outside the stage folders: {loose}"
    for stage in RANK:
        if not (PKG / f"{stage}.py").exists():
            init = PKG / stage / "__init__.py"
            assert init.exists(), f"drillscope/{stage}/ has no __init__.py"
            doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))) or ""
            assert "Imports:" in doc or stage == "cli", \
                f"drillscope/{stage}/__init__.py does not say what it may import"


@pytest.mark.parametrize("path", PACKAGE_FILES, ids=lambda p: str(p.relative_to(PKG)))
def test_imports_run_one_way(path):
    assert not direction_violations(REAL, path)


@pytest.mark.parametrize("path", PLUGIN_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_plugins_import_only_the_log_stage(path):
    assert not direction_violations(REAL, path)


def test_no_private_name_crosses_a_subpackage():
    found = [v for path in PACKAGE_FILES + PLUGIN_FILES for v in private_violations(REAL, path)]
    assert not found, "\n".join(found)


# --- the checker proves itself: each kind of violation planted into a copy of the tree ---

#: (file to write or extend, text to add, a fragment each new violation list must hold).
PLANTED = {
    "root import through the lazy API": (
        "drillscope/io/probe.py", "from drillscope import estimate\n", ["drillscope.estimation.estimator (estimate)"]),
    "relative root import through the lazy API": (
        "drillscope/io/probe.py", "from .. import simulate\n", ["drillscope.sim.simulate (simulate)"]),
    "attribute through the root": (
        "drillscope/estimation/probe.py", "import drillscope\n\n\ndef f():\n    return drillscope.simulate\n",
        ["drillscope.sim.simulate (simulate) against"]),
    "getattr through the root": (
        "drillscope/estimation/probe.py", "import drillscope as ds\n\nf = getattr(ds, 'load_preset')\n",
        ["drillscope.sim.scenario (load_preset) against"]),
    "submodule attribute through the root": (
        "drillscope/io/probe.py", "import drillscope\n\n\ndef f():\n    return drillscope.pipeline.fleet\n",
        ["drillscope.pipeline against", "drillscope.pipeline.fleet against"]),
    "import_module string": (
        "drillscope/io/probe.py", "import importlib\n\nm = importlib.import_module('drillscope.pipeline.fleet')\n",
        ["drillscope.pipeline.fleet against"]),
    "relative import_module string": (
        "drillscope/estimation/probe.py",
        "from importlib import import_module\n\nm = import_module('..sim.scenario', __package__)\n"
        "n = import_module('.fleet', 'drillscope.pipeline')\n",
        ["drillscope.sim.scenario against", "drillscope.pipeline.fleet against"]),
    "kernel string": (
        "drillscope/io/probe.py", "KERNELS = ('drillscope.detect.kernels:plan',)\n",
        ["drillscope.detect.kernels (plan) against"]),
    "import against the direction": (
        "drillscope/estimation/probe.py", "from ..sim.scenario import load_preset\n", ["drillscope.sim.scenario"]),
    "import inside a function": (
        "drillscope/report/probe.py", "def f():\n    from ..pipeline import fleet\n", ["drillscope.pipeline.fleet"]),
    "plugin importing a stage above io": (
        "plugins/drillscope_csv/probe.py", "from drillscope.estimation import estimator\n",
        ["drillscope.estimation.estimator against"]),
    "private name across subpackages": (
        "drillscope/pipeline/probe.py", "from ..sim.sweep import _FRICTION\n",
        ["takes _FRICTION from drillscope.sim.sweep"]),
    "private name through a module attribute": (
        "drillscope/pipeline/probe.py", "from ..sim import sweep\n\nx = sweep._RPM\n",
        ["takes _RPM from drillscope.sim.sweep"]),
    "private name through the root": (
        "drillscope/pipeline/probe.py", "import drillscope.sim.sweep\n\nx = drillscope.sim.sweep._axis_doc\n",
        ["takes _axis_doc from drillscope.sim.sweep"]),
    "private module across subpackages": (
        "drillscope/cli/probe.py", "from ..estimation import _hidden\n", ["takes _hidden from drillscope.estimation"]),
    "private kernel string": (
        "drillscope/pipeline/probe.py", "K = 'drillscope.io.qc:_time_order'\n",
        ["takes _time_order from drillscope.io.qc"]),
    "private name in a plugin": (
        "plugins/drillscope_csv/probe.py", "from drillscope.io.qc import _time_order\n",
        ["takes _time_order from drillscope.io.qc"]),
    "private name in the root's lazy table": (
        "drillscope/__init__.py", ("_API = {", '_API = {\n    "_FRICTION": "sim.sweep",'),
        ["takes _FRICTION from drillscope.sim.sweep"]),
    "lazy table of a stage reaching up": (
        "drillscope/io/__init__.py", ("_PLUGIN_API = {", '_PLUGIN_API = {"fleet_of": ".pipeline.fleet", '),
        ["drillscope.pipeline.fleet (fleet_of) against"]),
}

#: Imports the rule allows: planted, they add no violation.
CLEAN = {
    "io takes the version from the root": ("drillscope/io/probe.py", "from drillscope import __version__\n"),
    "estimation imports io": ("drillscope/estimation/probe.py", "from ..io.log import Log\nimport drillscope.io.log\n"
                              "x = drillscope.io.log.Log\n"),
    "a private name of its own stage": ("drillscope/sim/probe.py", "from .sweep import _FRICTION\n"),
    "the shared tools": ("drillscope/detect/probe.py", "from .._numba import njit\nfrom .. import _numba, errors\n"),
    "a plugin takes the reader toolkit": ("plugins/drillscope_csv/probe.py", "from drillscope.io import Log, qc\n"),
}


@pytest.fixture(scope="module")
def clean_copy(tmp_path_factory):  # type: ignore[no-untyped-def]
    """A copy of the tree's sources and the violations it already has."""
    root = tmp_path_factory.mktemp("tree")
    for part in (ROOT_MODULE, "plugins"):
        shutil.copytree(ROOT / part, root / part, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.so"))
    return root, set(violations(root))


def _plant(clean_copy, tmp_path, file: str, text) -> set[str]:  # type: ignore[no-untyped-def]
    source, before = clean_copy
    root = tmp_path / "tree"
    shutil.copytree(source, root)
    path = root / file
    if isinstance(text, tuple):  # (anchor, replacement) in an existing file
        anchor, replacement = text
        original = path.read_text(encoding="utf-8")
        assert original.count(anchor) == 1, f"{file} no longer holds {anchor!r} once; update the planted case"
        path.write_text(original.replace(anchor, replacement), encoding="utf-8")
    else:
        path.write_text((path.read_text(encoding="utf-8") if path.exists() else "") + text, encoding="utf-8")
    return set(violations(root)) - before


@pytest.mark.parametrize("case", PLANTED)
def test_the_checker_catches_a_planted_violation(case, clean_copy, tmp_path):  # type: ignore[no-untyped-def]
    file, text, expected = PLANTED[case]
    new = _plant(clean_copy, tmp_path, file, text)
    assert new, f"{case}: planted into {file}, not caught"
    for fragment in expected:
        assert any(fragment in v for v in new), f"{case}: no violation names {fragment!r}: {sorted(new)}"
    assert all(v.startswith(file + ":") for v in new), sorted(new)


@pytest.mark.parametrize("case", CLEAN)
def test_the_checker_lets_an_allowed_import_pass(case, clean_copy, tmp_path):  # type: ignore[no-untyped-def]
    file, text = CLEAN[case]
    assert _plant(clean_copy, tmp_path, file, text) == set()


def test_the_copy_is_checked_by_the_same_rule_as_the_tree(clean_copy):  # type: ignore[no-untyped-def]
    """The copy's own violations are the real tree's: the planted cases are measured by the
    rule the tree is held to."""
    _, before = clean_copy
    assert before == set(violations(ROOT))
