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


def _plotting_contracts(cfg):
    return [c for c in cfg["tool"]["importlinter"]["contracts"]
            if c.get("forbidden_modules") == ["matplotlib"]]


def test_the_plotting_contract_names_every_module_but_report():
    """docs/design.md principle 8: every module of passivearm is a source of the matplotlib
    contracts except report/ and the declared passivearm.robustness.report, so a new package
    has to be listed (or declared) before it can plot."""
    import pkgutil
    import tomllib

    import passivearm.robustness

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert cfg["tool"]["importlinter"]["include_external_packages"] is True
    sources = {m for c in _plotting_contracts(cfg) for m in c["source_modules"]}
    top = {f"passivearm.{m.name}" for m in pkgutil.iter_modules(passivearm.__path__)}
    rob = {f"passivearm.robustness.{m.name}"
           for m in pkgutil.iter_modules(passivearm.robustness.__path__)}
    declared = {"passivearm.report", "passivearm.robustness.report"}
    expected = (top - {"passivearm.robustness"}) | rob | {"passivearm", "passivearm.robustness"}
    assert sources == expected - declared


def test_the_plotting_contract_catches_a_new_matplotlib_import(tmp_path, monkeypatch):
    """A module outside report/ that imports matplotlib (here the simulation's result type)
    breaks `lint-imports`; the same tree without that line keeps every contract."""
    import shutil

    src = tmp_path / "src"
    pkg = Path(passivearm.__file__).resolve().parent
    shutil.copytree(pkg, src / "passivearm", ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [str(src), *sys.path])
    for name in [m for m in sys.modules if m == "passivearm" or m.startswith("passivearm.")]:
        monkeypatch.delitem(sys.modules, name)
    config = str(ROOT / "pyproject.toml")
    assert lint_imports(config_filename=config, no_cache=True, no_logo=True) == 0
    bad = src / "passivearm" / "sim" / "result.py"
    bad.write_text(bad.read_text() + "\nfrom matplotlib.figure import Figure  # noqa\n")
    assert lint_imports(config_filename=config, no_cache=True, no_logo=True) != 0
