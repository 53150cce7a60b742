"""The package's layers import downwards only (README: "How the code is laid out")."""

import ast
from pathlib import Path

import surfopt

ROOT = Path(surfopt.__file__).parent
#: Lower layers first; a module may import its own layer and the ones below it.
RANK = {
    "exceptions": 0,
    "limits": 0,
    "version": 0,
    "processes": 0,
    "grid": 1,
    "engine": 2,
    "evaluation": 3,
    "io": 3,
    "optimize": 4,
    "baselines": 5,
    "mesh": 5,
    "caps": 5,
    "export": 6,
    "tiles": 7,
    "plots": 7,
    "terrain": 7,
    "workflows": 8,
    "cli": 9,
    "__init__": 10,
    "__main__": 10,
    "warmup": 10,
}


def _layer(dotted: str) -> str:
    parts = dotted.split(".")
    if len(parts) > 1 and parts[1] not in RANK:  # a name of the package root itself
        return "__init__"
    return parts[1] if len(parts) > 1 else "__init__"


def upward_imports():
    """``(file, line, from_layer, to_module)`` of every relative import that goes up."""
    out = []
    for f in sorted(ROOT.rglob("*.py")):
        parts = list(f.relative_to(ROOT.parent).with_suffix("").parts)
        pkg = parts[:-1]
        me = _layer(".".join(parts))
        for node in ast.walk(ast.parse(f.read_text())):
            if not (isinstance(node, ast.ImportFrom) and node.level):
                continue
            base = pkg[: len(pkg) - node.level + 1] if node.level > 1 else pkg
            target = ".".join(base + ([node.module] if node.module else []))
            names = [target] if node.module else [f"{target}.{a.name}" for a in node.names]
            for mod in names:
                if RANK.get(_layer(mod), -1) > RANK[me]:
                    out.append((f.relative_to(ROOT), node.lineno, me, mod))
    return out


def test_every_module_has_a_layer():
    tops = {
        p.stem if p.is_file() else p.name
        for p in ROOT.iterdir()
        if p.suffix == ".py" or (p / "__init__.py").exists()
    }
    assert tops <= set(RANK), tops - set(RANK)


def test_no_layer_imports_one_above_it():
    assert upward_imports() == []


#: Applications of the workflows layer: none imports another, except that batch converts (what
#: two of them share, e.g. ``scoring``, is a module of the layer that is no application).
APPS = ("convert", "tiled", "outputs", "batch", "compare", "paper")


def cross_app_imports():
    """``(file, line, to_module)`` of every import from one workflow app into another."""
    out = []
    wf = ROOT / "workflows"
    for f in sorted(wf.rglob("*.py")):
        rel = f.relative_to(wf).with_suffix("").parts
        me = rel[0]
        if me not in APPS or me in ("tiled", "outputs"):
            continue  # convert's own helpers
        for node in ast.walk(ast.parse(f.read_text())):
            if not (isinstance(node, ast.ImportFrom) and node.level):
                continue
            pkg = ["workflows", *rel[:-1]]
            base = pkg[: len(pkg) - node.level + 1] if node.level > 1 else pkg
            target = base + (node.module.split(".") if node.module else [])
            names = [target] if node.module else [[*target, a.name] for a in node.names]
            for t in names:
                if len(t) > 1 and t[0] == "workflows" and t[1] in APPS:
                    other = t[1]
                    shared = me == "convert" and other in ("tiled", "outputs")
                    users = me in ("batch", "compare", "paper") and other in ("convert", "outputs")
                    if other != me and not shared and not users:
                        out.append((f.relative_to(ROOT), node.lineno, ".".join(t)))
    return out


def test_convert_does_not_import_the_comparison_app():
    assert cross_app_imports() == []


def upward_imports_of_a_fake(tmp_path, monkeypatch, layer, source):
    """:func:`upward_imports` of a fake package whose only module is ``layer/bad.py``."""
    fake = tmp_path / "surfopt" / layer
    fake.mkdir(parents=True)
    (tmp_path / "surfopt" / "__init__.py").write_text("")
    (fake / "__init__.py").write_text("")
    (fake / "bad.py").write_text(source)
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path / "surfopt")
    return [(str(f), m) for f, _, _, m in upward_imports()]


def test_the_checker_sees_an_import_from_the_package_root(tmp_path, monkeypatch):
    found = upward_imports_of_a_fake(
        tmp_path, monkeypatch, "export", "from .. import __version__\n"
    )
    assert found == [("export/bad.py", "surfopt.__version__")]


def test_the_checker_sees_an_upward_import(tmp_path, monkeypatch):
    # the rule can fail: a fake engine module importing a workflow is reported
    found = upward_imports_of_a_fake(
        tmp_path, monkeypatch, "engine", "from ..workflows import convert\n"
    )
    assert found == [("engine/bad.py", "surfopt.workflows")]


#: Strings that decide how long a method runs: only the workflows (which make the conversion's
#: one Deadline) and the optimizers themselves may spell them.
CLOCK_WORDS = {"practical", "paper", "default_time_limit"}


def clock_words(root=None):
    """``(file, line, word)`` of every string constant (docstrings aside) in the tiles, the
    mesh and the exporters that is one of :data:`CLOCK_WORDS`."""
    root = ROOT if root is None else root
    files = [*sorted((root / "tiles").rglob("*.py")), *sorted((root / "export").rglob("*.py"))]
    files += [root / "mesh.py"]
    out = []
    for f in files:
        if not f.exists():
            continue
        tree = ast.parse(f.read_text())
        docs = {
            id(n.body[0].value)
            for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef)) and n.body
            and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)
        }  # fmt: skip
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and id(node) not in docs:
                if isinstance(node.value, str) and node.value in CLOCK_WORDS:
                    out.append((f.relative_to(root), node.lineno, node.value))
    return out


def test_nothing_below_the_workflows_decides_a_clock_by_a_preset_or_its_keyword(tmp_path):
    assert clock_words() == []
    fake = tmp_path / "tiles"
    fake.mkdir()
    (fake / "bad.py").write_text('"""Doc: practical."""\nstall = preset == "practical"\n')
    assert clock_words(tmp_path) == [(Path("tiles/bad.py"), 2, "practical")]
