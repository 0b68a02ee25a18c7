"""The RealAIGym pendubot / acrobot benchmark (simulation v2), reproduced (docs/optimal.md).

- :mod:`~passivearm.realaigym.plant`: the benchmark's model and RK4, and the same arm as a
  :class:`~passivearm.model.PlanarArm` (:func:`plant_arm`);
- :mod:`~passivearm.realaigym.sim`: its simulation loop with the robustness effects and the
  trajectory CSV;
- :mod:`~passivearm.realaigym.score`: every criterion and the v2 RealAI score;
- :mod:`~passivearm.realaigym.robustness`: the six robustness tests and the overall score;
- :mod:`~passivearm.realaigym.lqr`: linearisation of the symbolic model and the top LQR;
- :mod:`~passivearm.realaigym.swingup`: trajectory optimisation + TVLQR + LQR;
- :mod:`~passivearm.realaigym.energy`: energy pumping through the coupling law + LQR;
- :mod:`~passivearm.realaigym.recover`: the optimised swing-up with delay compensation, a
  lost-plan detector and recovery by energy pumping.

``CONTROLLERS`` names the controllers ``passivearm benchmark realaigym`` runs; each is built
as ``CONTROLLERS[name](params)`` and is an object with ``reset()`` and ``__call__(x, t)``.
The optimisation needs CasADi (the ``codegen`` extra).
"""

from __future__ import annotations

from passivearm.errors import UnknownNameError
from passivearm.realaigym.plant import SYSTEMS, Parameters
from passivearm.realaigym.score import PUBLISHED_BEST, criteria, realai_score
from passivearm.realaigym.sim import Effects, Trajectory, simulate


def _trajopt_tvlqr(params):
    from passivearm.realaigym.swingup import SwingUpController

    return SwingUpController(params)


def _trajopt_tvlqr_recover(params):
    from passivearm.realaigym.recover import RecoveringSwingUp

    return RecoveringSwingUp(params)


def _coupling_energy(params):
    from passivearm.realaigym.energy import EnergyPumpingController

    return EnergyPumpingController(params)


#: controller name -> builder(params) (module doc)
CONTROLLERS = {"trajopt_tvlqr": _trajopt_tvlqr, "trajopt_tvlqr_recover": _trajopt_tvlqr_recover,
               "coupling_energy": _coupling_energy}


def build_controller(name: str, params: Parameters):
    """``CONTROLLERS[name](params)``; :class:`UnknownNameError` for another name."""
    if name not in CONTROLLERS:
        raise UnknownNameError(f"unknown controller {name!r}; use one of "
                               f"{', '.join(CONTROLLERS)}")
    return CONTROLLERS[name](params)


__all__ = ["CONTROLLERS", "PUBLISHED_BEST", "SYSTEMS", "Effects", "Parameters", "Trajectory",
           "build_controller", "criteria", "realai_score", "simulate"]
