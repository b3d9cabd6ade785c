"""The code's structure: who names run-folder files, the import graph and its layers, typed
overrides.

Static checks read the package's source with :mod:`ast` (no import); the property tests use
hypothesis where the input space is large (override values, config round trips, identities).
"""

from __future__ import annotations

import ast
import graphlib
import math
import re
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lmpflow
from lmpflow.io import folder
from lmpflow.model import config
from lmpflow.studies import sweep

PACKAGE = Path(lmpflow.__file__).parent
# "checkpoints" alone is also the HDF5 group of store.py: only "checkpoints/..." counts
RUN_FOLDER_NAMES = [folder.SCENE, folder.DECK, folder.LOG, folder.DATA, folder.H5, folder.STATE,
                    folder.CHECKPOINTS + "/", folder.DUMP, folder.LOCK, folder.SWEEP,
                    folder.SUMMARY, folder.OVERVIEW,
                    "ladder_row", "watchdog.", "deck.resume", "log.resume"]


def _modules(package: Path = PACKAGE) -> dict[str, Path]:
    out = {}
    for p in sorted(package.rglob("*.py")):
        parts = list(p.relative_to(package.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _docstrings(tree: ast.AST) -> set[int]:
    ids = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) and isinstance(
                body[0].value, ast.Constant):
            ids.add(id(body[0].value))
    return ids


def _path_literals(path: Path) -> list[tuple[int, str]]:
    """String constants (docstrings aside) used as a file name or path: the whole string,
    or its last path component, begins with a run-folder name."""
    tree = ast.parse(path.read_text())
    docs = _docstrings(tree)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            text = node.value.strip()
            last = text.rsplit("/", 1)[-1]
            if any(last.startswith(n) or text.startswith(n) for n in RUN_FOLDER_NAMES):
                found.append((node.lineno, node.value))
    return found


def test_only_the_folder_module_names_run_folder_files():
    """Every file name of a run or sweep folder lives in lmpflow/io/folder.py; a literal such as
    "state.json" anywhere else in the package fails this test."""
    offenders = {name: lits for name, p in _modules().items()
                 if name != "lmpflow.io.folder" and (lits := _path_literals(p))}
    assert offenders == {}


def test_the_path_check_can_fail(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text('"""doc naming state.json is fine"""\nX = out / "state.json"\n'
                   'Y = f"{d}/observables.h5"\nZ = "holds no run (see its log)"\n')
    assert [v for _, v in _path_literals(bad)] == ["state.json", "/observables.h5"]


def _package_of(name: str, path: Path) -> str:
    return name if path.name == "__init__.py" else name.rsplit(".", 1)[0]


def _import_lines(name: str, path: Path, modules: set[str]) -> list[tuple[int, str, str]]:
    """(line, package module, imported name) of every import of a package module by ``name``,
    at module level or inside functions; the name is "" for ``import X``, else the one
    ``from X import NAME`` binds (a submodule counts as the module imported)."""
    pkg = _package_of(name, path)
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[:len(pkg.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                out.append((node.lineno, sub, "") if sub in modules else
                           (node.lineno, target, alias.name))
        elif isinstance(node, ast.Import):
            out.extend((node.lineno, a.name, "") for a in node.names)
    return sorted({(ln, m, n) for ln, m, n in out if m in modules and m != name})


def _imports(name: str, path: Path, modules: set[str]) -> set[str]:
    """The package modules ``name`` imports, at module level or inside functions."""
    return {m for _, m, _ in _import_lines(name, path, modules)}


def test_no_import_cycle_and_no_upward_import():
    """The modules form a DAG (lazy imports inside functions count too), and no module
    imports the package that contains it (``from . import __version__`` was one)."""
    mods = _modules()
    graph = {name: _imports(name, p, set(mods)) for name, p in mods.items()}
    upward = {n: sorted(d for d in deps if n.startswith(d + ".")) for n, deps in graph.items()}
    assert {n: d for n, d in upward.items() if d} == {}
    graphlib.TopologicalSorter(graph).prepare()  # CycleError names the cycle


LAYERS = (
    ("lmpflow.errors", "lmpflow.version", "lmpflow.resources"),
    ("lmpflow.model",),
    ("lmpflow.contacts", "lmpflow.deck"),
    ("lmpflow.io",),
    ("lmpflow.simulate", "lmpflow.post"),
    ("lmpflow.figures",),
    ("lmpflow.studies",),
    ("lmpflow.bench",),
    ("lmpflow.cli", "lmpflow"),
    ("lmpflow.__main__",),
)
"""The layers of the package, lowest first: a module imports only from its own unit (the
package or module named here that holds it) and from the layers below its own; the units of one
layer import nothing of each other. From the bottom: the errors and versions every layer
raises and records; the scene's description (model: it reads configs and presets, no other
file); the pure steps on a scene (deck: render) and on one sample's contacts (contacts: the
statistics that simulate, io and post share); the files (io); the driver (simulate: resolve,
run, observe) beside the analysis of what it wrote (post, which needs no LAMMPS); figures;
studies and benchmarks that drive them all; the CLI and the public functions of ``lmpflow``.
"""


def _unit(name: str) -> tuple[int, str] | None:
    """(layer index, unit) of module ``name``: its longest prefix among :data:`LAYERS` (the
    unit ``lmpflow`` is ``lmpflow/__init__.py`` alone)."""
    found = [(len(u), i, u) for i, layer in enumerate(LAYERS) for u in layer
             if name == u or ("." in u and name.startswith(u + "."))]
    return max(found)[1:] if found else None


def layer_breaches(package: Path) -> list[str]:
    """Every import of the package at ``package`` against :data:`LAYERS`, as "path:line: rule";
    a module in no layer is one too."""
    mods = _modules(package)
    out = []
    for name, path in mods.items():
        where = _unit(name)
        rel = path.relative_to(package.parent)
        if where is None:
            out.append(f"{rel}: {name} is in no layer of LAYERS")
            continue
        layer, unit = where
        for line, target, _ in _import_lines(name, path, set(mods)):
            to = _unit(target)
            if to is None or to[1] == unit or to[0] < layer:
                continue
            rule = (f"{unit} and {to[1]} share layer {layer} and import nothing of each other"
                    if to[0] == layer else f"{unit} (layer {layer}) imports only layers below "
                    f"it, and {to[1]} is layer {to[0]}")
            out.append(f"{rel}:{line}: {name} imports {target}: {rule}")
    return sorted(set(out))


def test_imports_follow_the_layers():
    """No import, at module level or inside a function, runs against :data:`LAYERS`: the
    failure names the module, the line and the rule it breaks."""
    assert layer_breaches(PACKAGE) == []


def private_imports(package: Path) -> list[str]:
    """Every use of a private name (one underscore, not a dunder) of one package module by
    another: ``from lmpflow.x import _y``, or ``x._y`` on a module bound by an import."""
    mods = _modules(package)
    out = []
    for name, path in mods.items():
        rel = path.relative_to(package.parent)
        tree = ast.parse(path.read_text())
        for line, target, what in _import_lines(name, path, set(mods)):
            if _private(what):
                out.append(f"{rel}:{line}: {name} imports {target}.{what}")
        bound = set()  # the local names of imported package modules
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                bound.update(a.asname for a in node.names if a.asname and a.name in mods)
            elif isinstance(node, ast.ImportFrom):
                pkg = _package_of(name, path) if node.level else ""
                base = ".".join(pkg.split(".")[:len(pkg.split(".")) - node.level + 1]
                                + [node.module or ""]) if node.level else node.module
                bound.update(a.asname or a.name for a in node.names
                             if f"{base}.{a.name}".strip(".") in mods)
        plain = {a.name for node in ast.walk(tree) if isinstance(node, ast.Import)
                 for a in node.names if not a.asname and a.name in mods}  # import a.b.c
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Attribute) and _private(node.attr)):
                continue
            if isinstance(node.value, ast.Name) and node.value.id in bound:
                out.append(f"{rel}:{node.lineno}: {name} uses {node.value.id}.{node.attr}")
            elif _dotted(node.value) in plain:
                out.append(f"{rel}:{node.lineno}: {name} uses {_dotted(node.value)}.{node.attr}")
    return out


def _dotted(node: ast.expr) -> str:
    """``a.b.c`` for the expression ``a.b.c`` (names and attributes only), else ""."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    return ".".join([node.id, *reversed(parts)]) if isinstance(node, ast.Name) else ""


def _private(attr: str) -> bool:
    return attr.startswith("_") and not (attr.startswith("__") and attr.endswith("__"))


def test_no_module_uses_a_private_name_of_another():
    """A name with a leading underscore belongs to its module: another module that needs it
    needs a public name (the failure names the module, the line and the name)."""
    assert private_imports(PACKAGE) == []


def error_imports(package: Path) -> list[str]:
    """Every import of an error class of ``lmpflow/errors.py`` from another module."""
    errors = {n.name for n in ast.parse((package / "errors.py").read_text()).body
              if isinstance(n, ast.ClassDef)}
    mods = _modules(package)
    return [f"{p.relative_to(package.parent)}:{line}: {name} imports {what} from {target}"
            for name, p in mods.items() for line, target, what in _import_lines(name, p, set(mods))
            if what in errors and target != f"{package.name}.errors"]


def test_errors_come_from_the_errors_module():
    """ConfigError and its kin are imported from ``lmpflow.errors``, where they are defined,
    not through a module that imports them (which would tie the importer to that module)."""
    assert error_imports(PACKAGE) == []


def test_the_structure_checks_can_fail(tmp_path):
    """Each check finds the breach it is written for, in a package made to hold one."""
    pkg = tmp_path / "lmpflow"
    for sub in ("model", "io", "post"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "errors.py").write_text("")
    (pkg / "io" / "folder.py").write_text("def _name():\n    pass\n")
    (pkg / "post" / "analysis.py").write_text("X = 1\n")
    (pkg / "model" / "config.py").write_text(
        "from lmpflow.errors import X\n\n\ndef f():\n"
        "    from lmpflow.post.analysis import X\n    from lmpflow.io.folder import _name\n")
    (pkg / "io" / "store.py").write_text("from lmpflow.io import folder\nfolder._name()\n"
                                         "import lmpflow.io.folder\nlmpflow.io.folder._name()\n")
    (pkg / "odd.py").write_text("")
    assert layer_breaches(pkg) == [
        "lmpflow/model/config.py:5: lmpflow.model.config imports lmpflow.post.analysis: "
        "lmpflow.model (layer 1) imports only layers below it, and lmpflow.post is layer 4",
        "lmpflow/model/config.py:6: lmpflow.model.config imports lmpflow.io.folder: "
        "lmpflow.model (layer 1) imports only layers below it, and lmpflow.io is layer 3",
        "lmpflow/odd.py: lmpflow.odd is in no layer of LAYERS"]
    assert private_imports(pkg) == [
        "lmpflow/io/store.py:2: lmpflow.io.store uses folder._name",
        "lmpflow/io/store.py:4: lmpflow.io.store uses lmpflow.io.folder._name",
        "lmpflow/model/config.py:6: lmpflow.model.config imports lmpflow.io.folder._name"]
    (pkg / "errors.py").write_text("class ConfigError(ValueError):\n    pass\n")
    (pkg / "post" / "analysis.py").write_text("from lmpflow.errors import ConfigError\n")
    (pkg / "io" / "tables.py").write_text("from lmpflow.post.analysis import ConfigError\n")
    assert error_imports(pkg) == [
        "lmpflow/io/tables.py:1: lmpflow.io.tables imports ConfigError from lmpflow.post.analysis"]
    (pkg / "post" / "network.py").write_text("import lmpflow.simulate.runner\n")
    (pkg / "simulate").mkdir()
    (pkg / "simulate" / "__init__.py").write_text("")
    (pkg / "simulate" / "runner.py").write_text("")
    assert layer_breaches(pkg)[-1] == (
        "lmpflow/post/network.py:1: lmpflow.post.network imports lmpflow.simulate.runner: "
        "lmpflow.post and lmpflow.simulate share layer 4 and import nothing of each other")


# -- typed overrides --------------------------------------------------------------------------

def _toml(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)


values = st.one_of(st.booleans(), st.integers(-10**12, 10**12),
                   st.floats(allow_nan=False, allow_infinity=False),
                   st.text(st.characters(codec="ascii", exclude_categories=("Cc",)),
                           max_size=20))
keys = st.from_regex(r"\A[a-z][a-z_]{0,8}(\.[a-z][a-z_]{0,8}){0,2}\Z")


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(keys, values, max_size=5))
def test_cli_strings_parse_to_the_typed_overrides(over):
    """``KEY=VALUE`` (the CLI's form) parses to exactly the typed value, type included, and
    applying either form gives the same raw config."""
    text = [f"{k}={_toml(v)}" for k, v in over.items()]
    parsed = dict(config.parse_overrides(text))
    assert parsed.keys() == over.keys()
    for k, v in over.items():
        assert type(parsed[k]) is type(v) and (parsed[k] == v or (
            isinstance(v, float) and math.isnan(v)))
    base = {"material": {"mu": 0.1}, "stages": [{"type": "generate", "name": "gas"}]}
    flat = {k: v for k, v in over.items() if not k.startswith("stages")}

    def outcome(o):
        try:
            return config.apply_overrides(base, o)
        except config.ConfigError as err:  # e.g. a.b after a: the same message either way
            return str(err)

    assert outcome(flat) == outcome([f"{k}={_toml(v)}" for k, v in flat.items()])


def test_a_bare_word_stays_text_and_a_single_string_is_refused():
    assert config.parse_overrides(["integration.pair=granular"]) == [
        ("integration.pair", "granular")]
    with pytest.raises(config.ConfigError, match="a single string"):
        config.load("default", "material.mu=0")  # type: ignore[arg-type]
    with pytest.raises(config.ConfigError, match="expected key=value"):
        config.load("default", ["material.mu"])


@settings(max_examples=60, deadline=None)
@given(mu=st.floats(0, 10), kt=st.floats(0.01, 2), gamma_n=st.floats(0, 2000), n=st.integers(
    20, 5000), seed=st.integers(1, 900_000_000))
def test_a_stored_scene_reloads_as_the_same_scene(mu, kt, gamma_n, n, seed):
    """scene.json is Scene.to_dict(): it validates back into an equal Scene, whose JSON (and
    so every identity hashed from it) is the same."""
    scene = config.load("default", {"material.mu": mu, "material.kt_over_kn": kt,
                                    "material.gamma_n": gamma_n, "particles.n": n,
                                    "particles.seed": seed, "integration.force_unstable": True})
    again = config.from_dict(scene.to_dict())
    assert again == scene and again.to_json() == scene.to_json()


@settings(max_examples=25, deadline=None)
@given(st.lists(st.sampled_from([0.0, 1e-4, 0.1, 0.3, 1.0]), min_size=1, max_size=3,
                unique=True), st.sampled_from(["product", "zip"]))
def test_sweep_identities_do_not_depend_on_how_values_are_written(tmp_path_factory, mus, mode):
    """An axis value and the same value through a --set string give the same job identities
    (content addresses of the store), and expanding twice gives the same ones."""
    tmp = tmp_path_factory.mktemp("ids")
    spec = {"name": "t", "base": "default", "mode": mode, "axes": {"material.mu": mus}}
    a = sweep.expand(spec, tmp / "a", tmp / "store")
    b = sweep.expand(spec, tmp / "b", tmp / "store")
    assert sorted(a.jobs) == sorted(b.jobs)
    one = sweep.expand({"name": "t", "base": "default",
                        "set": [f"material.mu={_toml(mus[0])}"]}, tmp / "c", tmp / "store")
    first = sweep.expand({"name": "t", "base": "default", "axes": {"material.mu": mus[:1]}},
                         tmp / "d", tmp / "store")
    assert sorted(one.jobs) == sorted(first.jobs)


def test_shipped_study_identities_are_unchanged(tmp_path):
    """The store identities of every shipped study, as recorded before the architecture
    change (tests/data/identities.txt: each study's job ids)."""
    lines = (Path(__file__).parent / "data" / "identities.txt").read_text().splitlines()
    want = {ln.split()[0]: ln.split()[1:] for ln in lines if ln.strip() and ln[0] != "#"}
    got = {}
    for name in want:
        sw = sweep.expand(sweep.load_spec(name), tmp_path / name, tmp_path / "store")
        got[name] = sorted(sw.jobs)
    assert got == want
    assert re.fullmatch(r"[0-9a-f]{16}", got["friction"][0])


def test_identities_do_not_depend_on_the_package_version(tmp_path, monkeypatch):
    """A release (the package version moved in every module that holds it) leaves every
    shipped study's identities and the estimator key as they were: they depend on
    IDENTITY_VERSION and ESTIMATOR_VERSION, which are moved by hand only."""
    import importlib
    import sys

    from lmpflow.bench import convergence

    for name in _modules():
        if not name.endswith("__main__"):
            importlib.import_module(name)
    before = {name: sorted(sweep.expand(sweep.load_spec(name), tmp_path / "a" / name,
                                        tmp_path / "a" / "store").jobs)
              for name in ("friction", "gamma_n_chapter")}
    key = convergence.estimator_version()
    for mod in [m for n, m in sys.modules.items() if n.split(".")[0] == "lmpflow"]:
        if hasattr(mod, "__version__"):
            monkeypatch.setattr(mod, "__version__", "99.0.0")
    after = {name: sorted(sweep.expand(sweep.load_spec(name), tmp_path / "b" / name,
                                       tmp_path / "b" / "store").jobs)
             for name in before}
    assert after == before and convergence.estimator_version() == key
    import lmpflow.version as v

    monkeypatch.setattr(sweep, "IDENTITY_VERSION", v.IDENTITY_VERSION + "x")
    moved = sorted(sweep.expand(sweep.load_spec("friction"), tmp_path / "c" / "friction",
                                tmp_path / "c" / "store").jobs)
    assert moved != before["friction"]  # the identity does follow IDENTITY_VERSION


def test_the_public_functions_survive_importing_every_submodule():
    """A subpackage or module named like a public function of lmpflow (run, study, summary,
    analyse, render...) replaces it as an attribute once imported: every name of __all__ is
    still what lmpflow defines after importing the whole package."""
    import importlib

    before = {name: getattr(lmpflow, name) for name in lmpflow.__all__}
    for name in _modules():
        if not name.endswith("__main__"):
            importlib.import_module(name)
    assert {name: getattr(lmpflow, name) for name in lmpflow.__all__} == before
    assert callable(lmpflow.run) and callable(lmpflow.study) and callable(lmpflow.summary)


def test_overrides_apply_in_order_and_never_edit_the_callers_values():
    """A later override wins, also after a table set in between (as --set applies them);
    a typed value is copied, so a later dotted key does not edit the caller's table."""
    base = {"material": {"mu": 0.1}, "stages": [{"type": "generate", "name": "gas"}]}
    got = config.apply_overrides(base, ["material.mu=0.2", "material={mu=0.5}",
                                        "material.mu=0.3"])
    assert got["material"] == {"mu": 0.3}
    table = {"mu": 0.5}
    got = config.apply_overrides(base, [("material", table), ("material.kn", 2e5)])
    assert got["material"] == {"mu": 0.5, "kn": 2e5} and table == {"mu": 0.5}


def private_uses_in(files: list[Path], package: Path = PACKAGE) -> list[str]:
    """Every use, in scripts outside the package (the tests), of a private name of a package
    module: ``from lmpflow.x import _y``, ``x._y`` on an imported package module (also
    ``x._Y.z``), or ``monkeypatch.setattr(x, "_y", ...)``."""
    mods = set(_modules(package))
    out = []
    for path in files:
        tree = ast.parse(path.read_text())
        bound = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                bound.update(a.asname for a in node.names if a.asname and a.name in mods)
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                for a in node.names:
                    if node.module in mods and _private(a.name):
                        out.append(f"{path.name}:{node.lineno}: imports {node.module}.{a.name}")
                    if f"{node.module}.{a.name}" in mods:
                        bound.add(a.asname or a.name)
        plain = {a.name for node in ast.walk(tree) if isinstance(node, ast.Import)
                 for a in node.names if not a.asname and a.name in mods}
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and _private(node.attr) and (
                    (isinstance(node.value, ast.Name) and node.value.id in bound)
                    or _dotted(node.value) in plain):
                out.append(f"{path.name}:{node.lineno}: uses {_dotted(node)}")
            elif (isinstance(node, ast.Call) and _dotted(node.func).endswith("setattr")
                  and len(node.args) >= 2 and isinstance(node.args[0], ast.Name)
                  and node.args[0].id in bound and isinstance(node.args[1], ast.Constant)
                  and isinstance(node.args[1].value, str) and _private(node.args[1].value)):
                out.append(f"{path.name}:{node.lineno}: patches {node.args[0].id}."
                           f"{node.args[1].value}")
    return out


def test_tests_use_public_names_only():
    """A test reaches the package through its public names (or a public hook such as
    :class:`lmpflow.simulate.hooks.RunHooks`), never a module's private one: a refactor
    that keeps the public API keeps the tests."""
    assert private_uses_in(sorted(Path(__file__).parent.glob("*.py"))) == []


def test_the_test_check_can_fail(tmp_path):
    bad = tmp_path / "test_bad.py"
    bad.write_text("from lmpflow.simulate import runner\nfrom lmpflow.io.store import _x\n"
                   "import lmpflow.io.h5writer as w\n"
                   "def test(monkeypatch):\n    runner._Driver.record\n    w._wait()\n"
                   "    monkeypatch.setattr(runner, '_Driver', None)\n")
    assert sorted(f.split(": ", 1)[1] for f in private_uses_in([bad])) == [
        "imports lmpflow.io.store._x", "patches runner._Driver", "uses runner._Driver",
        "uses w._wait"]
