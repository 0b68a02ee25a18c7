"""The layer contract of pyproject.toml ([tool.importlinter]): lower layers never import higher
ones, the kernels import nothing of passivearm but errors, no import cycles between siblings.
CI also runs it as ``lint-imports``; this test makes the README's test command check it."""

import sys
from pathlib import Path

import pytest
from importlinter.cli import lint_imports

import passivearm

ROOT = Path(__file__).resolve().parents[1]


def test_layer_contract_holds(monkeypatch):
    src = Path(passivearm.__file__).resolve().parents[1]
    if src != ROOT / "src":
        pytest.skip(f"passivearm is imported from {src}, not this checkout's src/")
    monkeypatch.chdir(ROOT)
    monkeypatch.setattr(sys, "path", [str(src), *sys.path])
    assert lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True,
                        no_logo=True) == 0


def test_layer_contract_catches_an_upward_import(tmp_path, monkeypatch):
    """The contract is not vacuous: a kernel importing the model layer breaks it."""
    src = tmp_path / "src"
    pkg = Path(passivearm.__file__).resolve().parent
    import shutil

    shutil.copytree(pkg, src / "passivearm", ignore=shutil.ignore_patterns("__pycache__",
                                                                           "data"))
    bad = src / "passivearm" / "kernels" / "linalg.py"
    bad.write_text(bad.read_text() + "\nimport passivearm.model.planar  # noqa\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [str(src), *sys.path])
    for name in [m for m in sys.modules if m == "passivearm" or m.startswith("passivearm.")]:
        monkeypatch.delitem(sys.modules, name)
    assert lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True,
                        no_logo=True) != 0


def test_the_contract_ignores_no_import():
    """No exception in the contract: every import obeys the layers (SimResult.animate reaches
    the viewer through the animator the package root installs, not an upward import)."""
    import tomllib

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    for contract in cfg["tool"]["importlinter"]["contracts"]:
        assert not contract.get("ignore_imports"), contract["name"]
    from passivearm.sim import result

    assert result._animator is not None  # installed by `import passivearm`
