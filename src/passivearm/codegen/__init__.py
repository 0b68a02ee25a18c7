"""Generated code from the symbolic model: the coupling controller as embedded C
(docs/codegen.md).

:func:`export_c` writes a controller as dependency-free C99 (header, source in double and
single precision, a README, an example 1 kHz loop); :class:`CController` compiles and loads
it through cffi with the interface of :class:`~passivearm.control.CouplingController`. The
``passivearm export-c`` command (:mod:`passivearm.cli.export_c`) drives :func:`export_c`.
Needs the ``codegen`` extra (CasADi; cffi to call the C from Python).
"""

from passivearm.codegen.ccontroller import CController, CMemory
from passivearm.codegen.export import export_c, export_files

__all__ = ["CController", "CMemory", "export_c", "export_files"]
