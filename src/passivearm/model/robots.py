"""Public robot descriptions shipped by the PyPI package ``example-robot-data`` (UR3/5/10,
Franka Panda, xArm7, Kinova, Z1, ...), located on disk for the loaders.

    from passivearm.model.robots import robot_path
    arm = load_urdf(robot_path("ur_description/urdf/ur5_robot.urdf"), passive=["wrist_1_joint"])

Install with ``pip install 'passivearm[robots]'`` (the package is about 130 MB).
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

from passivearm.errors import ConfigError, ModelFileError


def robots_dir() -> Path:
    """The ``robots/`` folder of the installed ``example-robot-data``; ConfigError if absent."""
    try:
        d = distribution("example-robot-data")
    except PackageNotFoundError:
        raise ConfigError("public robot files need the package example-robot-data: pip install "
                          "'passivearm[robots]'") from None
    p = Path(str(d.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    if not p.is_dir():
        raise ConfigError(f"example-robot-data is installed but {p} is missing; reinstall it")
    return p


def robot_path(relative: str) -> Path:
    """Path of a file inside example-robot-data's ``robots/`` (e.g.
    ``"panda_description/urdf/panda.urdf"``); ModelFileError if it does not exist."""
    p = robots_dir() / relative
    if not p.is_file():
        raise ModelFileError(f"{relative} is not in example-robot-data ({robots_dir()})")
    return p
