"""Files shipped with the package: the paper arm as URDF and MJCF (:mod:`passivearm.data.models`)."""
