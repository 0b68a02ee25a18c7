"""Files shipped with the package: the paper arm and example arms as URDF and MJCF
(:mod:`passivearm.data.models`)."""
