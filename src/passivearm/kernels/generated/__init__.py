"""Kernels generated from the symbolic model (passivearm.model.symbolic.generate); do not
edit the modules here by hand: regenerate them (``python -m passivearm.model.symbolic.generate``).

planar     straight-line M, b, tip kinematics, closed-form solves, the control period and the
           RK4 step of planar arms with 2 and 3 joints (any parameters)
"""
