"""What kind of arm file a path or an XML text is (no engine needed)."""

from __future__ import annotations

import io
import os
import xml.etree.ElementTree as ET
from pathlib import Path

from passivearm.errors import ModelFileError

#: file suffix -> kind
SUFFIX_KIND = {".urdf": "urdf", ".xml": "mjcf", ".mjcf": "mjcf"}


def root_tag(text: str) -> str | None:
    """Tag of the first element of an XML text, or None if it does not parse."""
    try:
        for _, el in ET.iterparse(io.StringIO(text), events=("start",)):
            return el.tag
    except ET.ParseError:
        return None
    return None


def file_kind(source) -> str:
    """``"urdf"`` or ``"mjcf"`` for a path (by suffix, else by root element) or XML text."""
    if isinstance(source, str) and source.lstrip().startswith("<"):
        text, label = source, "<XML string>"
    else:
        path = Path(os.fspath(source))
        if path.suffix.lower() in SUFFIX_KIND:
            return SUFFIX_KIND[path.suffix.lower()]
        if not os.path.lexists(path):
            raise ModelFileError(f"arm file '{path}' not found")
        from passivearm._files import open_regular

        with open_regular(path, "arm file", "model", error=ModelFileError) as f:
            text, label = f.read(1 << 16).decode("utf-8", "replace"), str(path)
    tag = root_tag(text)
    if tag == "robot":
        return "urdf"
    if tag == "mujoco":
        return "mjcf"
    raise ModelFileError(f"{label}: neither URDF (<robot>) nor MJCF (<mujoco>); give a .urdf "
                         "or .xml file")
