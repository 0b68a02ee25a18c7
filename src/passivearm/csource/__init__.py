"""The C text of a coupling controller from its data, and its build (docs/codegen.md).

A layer below control: it takes a controller as plain values (the ``spec`` of
:func:`passivearm.control.compiled.controller_spec`) with the arm and coordinates its terms
are generated from, so that both the C backend of CompiledLaw/CompiledStep (control) and
the export of :mod:`passivearm.codegen` (above control) render the same text.

    render.py     {<prefix>.h, <prefix>.c} of one precision from (spec, arm, coords)
    templates.py  the C template files (``c/``), one job each
    pyc.py        C from the numba kernels' own source (a translator of their subset)
    formulas.py   the kernels translated and their C signatures: eq (9) with anti-windup,
                  the reference, the clip, the torque bound, the stacked law with its
                  policies (the formulas the C shares with the compiled Python paths)
    build.py      the C compiler, the strict check, the private cache of built libraries
    extension.py  the CPython extension behind CompiledLaw/CompiledStep, keyed by the
                  controller's data (a cache hit renders nothing)

Importing this package imports no CasADi; rendering the terms needs it (the ``codegen``
extra).
"""
