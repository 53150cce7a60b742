"""The package's layers import downwards only (README: "How the code is laid out")."""

import ast
from pathlib import Path

import surfopt

ROOT = Path(surfopt.__file__).parent
#: Lower layers first; a module may import its own layer and the ones below it.
RANK = {
    "exceptions": 0,
    "limits": 0,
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


def test_the_checker_sees_an_upward_import(tmp_path, monkeypatch):
    # the rule can fail: a fake engine module importing a workflow is reported
    fake = tmp_path / "surfopt" / "engine"
    fake.mkdir(parents=True)
    (tmp_path / "surfopt" / "__init__.py").write_text("")
    (fake / "__init__.py").write_text("")
    (fake / "bad.py").write_text("from ..workflows import convert\n")
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path / "surfopt")
    assert [(str(f), m) for f, _, _, m in upward_imports()] == [
        ("engine/bad.py", "surfopt.workflows")
    ]
