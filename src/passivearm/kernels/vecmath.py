"""Sines and cosines of several angles in one call, on glibc's vector math library (libmvec):

    (sin x_0, ..., sin x_(L-1), cos x_0, ..., cos x_(L-1)) = sincos_lanes((x_0, ..., x_(L-1)))

x (L,) rad as a tuple of float64, L = :data:`LANES`: 8 on a CPU with AVX-512 (libmvec's
``_ZGVeN8v_sin``, ``_ZGVeN8v_cos``), 4 with AVX2 (``_ZGVdN4v_*``), each value within 4 units
in the last place of the scalar one (libmvec's stated bound). The generated chain functions
(passivearm.model.symbolic.chain) take all their joints' sines and cosines in one such call
instead of one libm call per angle (about 12 ns instead of 70 ns for the Panda's six angles
on one core).

:data:`LANES` is 0 where the call is not available: no libmvec (not glibc on x86-64), a CPU
without AVX2, or numba compiling for a CPU other than this machine's (``NUMBA_CPU_NAME`` /
``NUMBA_CPU_FEATURES``: the vector argument's registers depend on the target's features),
or ``PASSIVEARM_VECMATH=0``; the generated code then calls math.sin and math.cos.
"""

from __future__ import annotations

import os
import platform
import sys

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.extending import intrinsic

#: libmvec's function names per width (the x86-64 vector function ABI: e = AVX-512, d = AVX2)
_NAMES = {8: ("_ZGVeN8v_sin", "_ZGVeN8v_cos"), 4: ("_ZGVdN4v_sin", "_ZGVdN4v_cos")}


def _lanes() -> int:
    """The width of :func:`sincos_lanes` on this machine (module doc), libmvec loaded."""
    import llvmlite.binding as llb
    import numba

    if os.environ.get("PASSIVEARM_VECMATH", "1") == "0":
        return 0
    if not sys.platform.startswith("linux") or platform.machine() != "x86_64":
        return 0
    if numba.config.CPU_NAME or numba.config.CPU_FEATURES:
        return 0
    features = llb.get_host_cpu_features()
    width = 8 if features.get("avx512f") else 4 if features.get("avx2") else 0
    if width:
        try:
            llb.load_library_permanently("libmvec.so.1")
        except RuntimeError:
            return 0
    return width


#: the number of angles of one :func:`sincos_lanes` call (module doc); 0: not available
LANES = _lanes()


@intrinsic
def sincos_lanes(typingctx, x):
    """(sin x, cos x) of the LANES angles of the tuple x, as one tuple of 2 LANES float64
    (module doc)."""
    if not (LANES and isinstance(x, types.UniTuple) and x.count == LANES
            and x.dtype == types.float64):
        raise TypingError(f"sincos_lanes takes a tuple of {LANES} float64 (LANES)")
    width = LANES

    def codegen(context, builder, signature, args):
        vty = ir.VectorType(ir.DoubleType(), width)
        v = ir.Constant(vty, ir.Undefined)
        for i, a in enumerate(cgutils.unpack_tuple(builder, args[0], width)):
            v = builder.insert_element(v, a, ir.Constant(ir.IntType(32), i))
        out = []
        for name in _NAMES[width]:
            fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vty, [vty]),
                                                name)
            r = builder.call(fn, [v])
            out += [builder.extract_element(r, ir.Constant(ir.IntType(32), i))
                    for i in range(width)]
        return context.make_tuple(builder, signature.return_type, out)

    return types.UniTuple(types.float64, 2 * width)(x), codegen


__all__ = ["LANES", "sincos_lanes"]
