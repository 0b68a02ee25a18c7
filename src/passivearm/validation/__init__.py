"""Validation: the models, kinematics and closed loops of passivearm checked against
independent engines (Pinocchio, MuJoCo) and finite differences (``passivearm crosscheck``)."""
