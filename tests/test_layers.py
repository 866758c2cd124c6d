"""The layers of docs/architecture.md, as import-linter contracts in pyproject.toml
(``[tool.importlinter]``), checked over every package with the imports inside
functions counted; and no private name of another module or package reached into."""
import ast
import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("blocks", "plant", "controllers", "fmus", "orchestrator")


def config() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]


def test_every_layer_contract_is_kept():
    lint = Path(sys.executable).with_name("lint-imports")
    run = subprocess.run([str(lint), "--no-cache", "--config", str(ROOT / "pyproject.toml")],
                         cwd=ROOT, capture_output=True, text=True, timeout=120,
                         env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    assert f"Contracts: {len(config()['contracts'])} kept, 0 broken." in run.stdout


def test_the_contracts_cover_every_package_and_count_imports_inside_functions():
    import grimp
    assert set(config()["root_packages"]) == set(PACKAGES) == {
        p.name for p in ROOT.iterdir() if (p / "__init__.py").is_file()}
    graph = grimp.build_graph(*PACKAGES, cache_dir=None)     # (writes nothing)
    # load_network imports the formation builder inside the function (the CLI's start-up)
    assert graph.direct_import_exists(importer="orchestrator.formation.load",
                                      imported="orchestrator.formation.builder")


def code_strings(tree):
    """The string constants of a module's code (its docstrings left out)."""
    docs = {id(n.body[0].value) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and n.body and isinstance(n.body[0], ast.Expr)}
    return [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
            and isinstance(n.value, str) and id(n) not in docs]


def test_the_core_builds_no_formation_name():
    # what the master and the results once built: a follower's controller column
    # (f"{f}_ctrl.e_L"), the singularity guard's message, the formation's metrics
    core = [ROOT / "orchestrator" / d for d in ("fmi", "networks", "running", "files")]
    for f in (p for d in core for p in d.rglob("*.py")):
        tree = ast.parse(f.read_text())
        names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
        names |= {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
        assert not names & {"formation", "formation_metrics", "Formation", "DIVERGENCE_BOUND"}, f
        for text in code_strings(tree):
            assert not text.startswith("_ctrl."), f"{f.relative_to(ROOT)}: {text!r}"
            assert "singularity guard" not in text, f"{f.relative_to(ROOT)}: {text!r}"


# a private name reached into, allowed while the module that owns it says why; an entry
# that is no longer in the tree fails, so the list shrinks with the code
ALLOWED_PRIVATE: set = set()   # none left: peers read libcosim's public time series


def private_reaches():
    """``(file, name)`` of every private name of another module or package: imported
    (``from x import _y``, ``import x._y``, ``from x._y import z``) or read as an
    attribute of an imported module (``fmi2._functions``), or fmpy's handles that the
    master once used (``._functions``, ``._cache``, ``._initialized`` on anything but
    ``self``)."""
    found = set()
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            rel = str(f.relative_to(ROOT))
            text = f.read_text()
            tree = ast.parse(text)
            imported = set()
            for node in ast.walk(tree):
                if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    parts = node.module.split(".")
                    if any(p.startswith("_") and not p.startswith("__") for p in parts):
                        found.add((rel, node.module))
                    for a in node.names:
                        if a.name.startswith("_") and not a.name.startswith("__"):
                            found.add((rel, f"{node.module}.{a.name}"))
                        imported.add(a.asname or a.name)
                elif isinstance(node, ast.Import):
                    for a in node.names:
                        if any(p.startswith("_") and not p.startswith("__")
                               for p in a.name.split(".")):
                            found.add((rel, a.name))
                        imported.add((a.asname or a.name).split(".")[0])
            for node in ast.walk(tree):
                if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                        and node.value.id in imported and node.attr.startswith("_")
                        and not node.attr.startswith("__") and node.value.id != "os"):
                    found.add((rel, f"{node.value.id}.{node.attr}"))
            for name in re.findall(r"(?<!self)\.(_functions|_cache|_initialized)\b", text):
                found.add((rel, f".{name}"))
    return found


def test_no_private_names_of_another_module_or_package():
    found = private_reaches()
    assert found - ALLOWED_PRIVATE == set(), sorted(found - ALLOWED_PRIVATE)
    assert ALLOWED_PRIVATE - found == set(), f"no longer in the tree: {ALLOWED_PRIVATE - found}"
