"""Identification of an arm's dynamic parameters from recorded motor torques and measured
positions (docs/method.md section 13): the regressor and base parameters
(:mod:`~passivearm.ident.regressor`), excitation for arms with passive joints
(:mod:`~passivearm.ident.excitation`), least squares with zero-phase derivatives
(:mod:`~passivearm.ident.estimate`); the commands ``passivearm identify`` and ``excite``
are in :mod:`passivearm.cli.identify`.
"""

from passivearm.ident.estimate import Identification, Record, identify, load_record, save_arm
from passivearm.ident.excitation import Excitation, excitation, fourier_reference, run_excitation
from passivearm.ident.regressor import BaseParameters, Regressor, base_parameters, regressor

__all__ = ["BaseParameters", "Excitation", "Identification", "Record", "Regressor",
           "base_parameters", "excitation", "fourier_reference", "identify", "load_record",
           "regressor", "run_excitation", "save_arm"]
