"""The house's shape: the stages of ``synthesis/`` import only downwards, and no module imports one that
imports it back, directly or through others (the contracts are in ``pyproject.toml``, read by import-linter;
the circles between single modules are found over grimp's import graph, the one import-linter builds)."""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import grimp

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).with_name("lint-imports")


def circles(*packages: str) -> list[tuple[str, ...]]:
    """Every direct import ``a -> b`` for which ``b`` leads back to ``a``, as the chain ``a, b, ..., a``."""
    graph = grimp.build_graph(*packages, cache_dir=None)
    found = []
    for a in sorted(graph.modules):
        for b in sorted(graph.find_modules_directly_imported_by(a)):
            back = graph.find_shortest_chain(importer=b, imported=a)
            if back:
                found.append((a, *back))
    return found


def lint(config: Path, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(LINT), "--config", str(config), "--no-cache"], cwd=cwd, capture_output=True,
                          text=True, env={"PYTHONPATH": str(cwd), "PATH": "/usr/bin:/bin"})


def test_the_stages_import_only_downwards():
    r = lint(ROOT / "pyproject.toml", ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "0 broken" in r.stdout


def test_no_module_imports_one_that_imports_it_back():
    assert circles("synthesis", "swdnn") == []


def test_the_checks_catch_an_upward_import_and_a_circle(tmp_path, monkeypatch):
    pkg = tmp_path / "house"
    for name, body in {"__init__.py": "", "low.py": "def f():\n    from house.high import g\n",
                       "high.py": "from house.low import f\ng = 1\n",
                       "mid/__init__.py": "", "mid/a.py": "from house.mid.b import x\ny = 1\n",
                       "mid/b.py": "x = 1\ndef h():\n    from house.mid import a\n"}.items():
        (pkg / name).parent.mkdir(parents=True, exist_ok=True)
        (pkg / name).write_text(body)
    (tmp_path / "pyproject.toml").write_text(textwrap.dedent("""
        [tool.importlinter]
        root_packages = ["house"]
        [[tool.importlinter.contracts]]
        name = "downwards"
        type = "layers"
        layers = ["house.high", "house.low"]
    """))
    r = lint(tmp_path / "pyproject.toml", tmp_path)
    assert r.returncode != 0 and "house.low -> house.high" in r.stdout
    monkeypatch.syspath_prepend(str(tmp_path))
    found = {c[:2] for c in circles("house")}
    assert ("house.low", "house.high") in found and ("house.mid.a", "house.mid.b") in found
