"""The distribution's metadata: the licence pyproject declares is the LICENSE file it ships."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_license_file_is_the_declared_bsd_3_clause():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert cfg["project"]["license"] == {"text": "BSD-3-Clause"}
    assert cfg["tool"]["setuptools"]["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("BSD 3-Clause License\n")
    assert "Copyright (c) 2026, The passivearm developers" in text
    for clause in ("1. Redistributions of source code", "2. Redistributions in binary form",
                   "3. Neither the name of the copyright holder"):
        assert clause in text
