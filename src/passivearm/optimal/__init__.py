"""Optimal control of arms with passive joints: trajectory optimisation over brake modes
(:mod:`passivearm.optimal.modes`)."""
