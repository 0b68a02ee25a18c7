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


#: MJCF elements whose ``file`` names a file, and the ``<compiler>`` folders it is found in
_FILE_DIRS = {"include": (), "model": (), "mesh": ("meshdir", "assetdir"),
              "hfield": ("meshdir", "assetdir"), "skin": ("meshdir", "assetdir"),
              "texture": ("texturedir", "assetdir")}


def check_named_files(text: str, base_dir, label: str, _depth: int = 0) -> None:
    """Every file an MJCF or URDF text names (``<include file>``, mesh, height-field, skin
    and texture files; a URDF's ``<mesh filename>``) that exists must be a regular file of
    at most ``passivearm._files.LIMITS["model"]`` bytes; :class:`ModelFileError` naming it
    otherwise (the engines read them with blocking reads: a ``/dev/zero`` mesh or a FIFO
    include hung the load). Included MJCF files are checked in turn (8 levels at most). A
    file that does not exist is left to the engine's own message."""
    from passivearm._files import open_regular, read_text

    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return  # the engine says what is wrong with the XML
    base = Path(base_dir)
    compiler = root.find(".//compiler")
    dirs = {k: (compiler.get(k) if compiler is not None else None) or ""
            for k in ("meshdir", "texturedir", "assetdir")}
    for el in root.iter():
        name = el.get("file") if el.tag in _FILE_DIRS else (
            el.get("filename") if el.tag == "mesh" else None)
        if not name or "://" in name:
            continue
        folders = [dirs[k] for k in _FILE_DIRS.get(el.tag, ()) if dirs[k]] or [""]
        for folder in folders:
            p = Path(name) if os.path.isabs(name) else base / folder / name
            if not os.path.lexists(p):
                continue
            what = f"the <{el.tag}> file of {label},"
            if el.tag == "include":
                if _depth >= 8:
                    raise ModelFileError(f"{label}: <include> files nest deeper than 8 levels")
                check_named_files(read_text(p, what, "model", error=ModelFileError),
                                  base, label, _depth + 1)
            else:
                open_regular(p, what, "model", error=ModelFileError).close()
