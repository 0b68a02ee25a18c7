"""The C text of an exported controller, as :class:`string.Template` files in ``c/`` (one
job each; ``$P`` is the symbol prefix, ``$PU`` its upper case):

    header.h        <prefix>.h: the API, status codes, the memory struct
    step.c          <prefix>.c: the constants, the translated formulas (``$SHARED``), the
                    generated terms (M, b, y, J_y, Jdot_y qd), the reference and eq (9)
                    calls, one control period, <prefix>_step, <prefix>_law; the law
                    (``$LAW``) is law.c
    law.c           the closed-form solve the translated regular case calls (arms of up
                    to 3 joints: ``closed_solve``, on the generated ``${P}_solve``), then
                    the translated law's call (NULL brakes, a stop's torque zeroed)
    atan2.c, tanh.c the two functions without a library call (where the terms need them)
    example_loop.c  a 1 kHz loop closed on the controller's own model
    README.md       the export's README
    pyext.c         the CPython extension behind CompiledLaw/CompiledStep

Which formula is written where, and which are generated (:mod:`passivearm.csource.render`):
the terms and, for arms of up to 3 joints, the closed-form solve are emitted from the
symbolic model (:mod:`passivearm.model.symbolic.emit`); eq (9) with anti-windup, the
reference, the clip, the torque bound, the stacked law with its policies and its
straight-line regular case are translated from the numba kernels' own source
(:mod:`passivearm.csource.formulas`, :mod:`passivearm.csource.pyc`); the templates hold the
API around them (docs/codegen.md, "How it is generated").
"""

from __future__ import annotations

import functools
from importlib import resources
from string import Template

#: the template files (``c/``), in the order :func:`digest` reads them
FILES = ("header.h", "step.c", "law.c", "atan2.c", "tanh.c", "example_loop.c", "README.md",
         "pyext.c")


@functools.cache
def text(name: str) -> str:
    """The text of template ``name`` (one of :data:`FILES`)."""
    return (resources.files(__package__) / "c" / name).read_text()


def template(name: str) -> Template:
    """Template ``name`` as a :class:`string.Template`; ``step.c`` with law.c in place of
    ``$LAW`` (one template: the law's placeholders are the source's)."""
    t = text(name)
    if name == "step.c":
        t = t.replace("$LAW\n", text("law.c"))
    return Template(t)


def digest_texts() -> list[str]:
    """Every template's text (part of the cache key of the compiled controllers)."""
    return [text(n) for n in FILES]


__all__ = ["FILES", "digest_texts", "template", "text"]
