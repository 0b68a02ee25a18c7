"""Example arms shipped with passivearm, as URDF and MJCF files.

=========================  ==================================================================
``arai_tachi.urdf``        the paper's 2-DOF horizontal arm (docs/method.md section 6), Pinocchio
``arai_tachi.xml``         the same arm in MJCF, MuJoCo
``planar3_rrp.xml``        planar 3-link arm, joints 1-2 active, joint 3 passive with brake
``planar3_rpp.xml``        planar 3-link arm, joint 1 active, joints 2-3 passive with brakes
``spatial6_failed.xml``    6-joint spatial arm under gravity, joint 4 failed (passive, free)
``spatial6_failed.urdf``   the same spatial arm in URDF
=========================  ==================================================================

Use :func:`path` to get a file: ``load_mjcf(path("arai_tachi.xml"))``.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from passivearm.errors import ModelFileError


def path(name: str) -> Path:
    """Filesystem path of the shipped model file ``name`` (e.g. ``"arai_tachi.xml"``)."""
    p = Path(str(resources.files(__name__).joinpath(name)))
    if not p.is_file():
        avail = sorted(f.name for f in p.parent.iterdir()
                       if f.suffix in (".xml", ".urdf"))
        raise ModelFileError(f"no shipped model file {name!r}; available: {avail}")
    return p
