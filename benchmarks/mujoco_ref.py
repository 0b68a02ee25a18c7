"""MuJoCo stepping the paper's arm (shipped MJCF, RK4 at 1 ms) with a controller called from
Python every step: read qpos/qvel, write ctrl, ``mujoco.mj_step``."""

from __future__ import annotations

import os

import mujoco
import numpy as np

from passivearm.data.models import __file__ as _models_init


def mjcf_path() -> str:
    return os.path.join(os.path.dirname(_models_init), "arai_tachi.xml")


def rollout(step, q0, *, duration=3.0, dt=1e-3):
    """Run ``tau = step(t, q, qd)`` at 1 kHz on MuJoCo; returns final (q, qd)."""
    m = mujoco.MjModel.from_xml_path(mjcf_path())
    m.opt.timestep = dt
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    d = mujoco.MjData(m)
    d.qpos[:] = q0
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl
    for k in range(int(round(duration / dt))):  # as passivearm: N periods, N + 1 samples
        tau = step(k * dt, qpos, qvel)
        ctrl[0] = tau[0]
        mujoco.mj_step(m, d)
    return np.array(d.qpos), np.array(d.qvel)
