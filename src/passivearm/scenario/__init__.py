"""``passivearm simulate SCENARIO.toml [--out DIR]``: a user-described simulation.

A scenario file (TOML, read with :mod:`tomllib`) names the arm, its passive joints, the
controlled coordinate, the reference, the gains, the duration, a brake schedule, the torque
limit and the singularity policy; the schema is in ``docs/scenario.md`` and an example in
``examples/step_y.toml``. Every key is checked: a wrong value or an unknown key is a
:class:`~passivearm.errors.ConfigError` whose one-line message names the key and the value
(the CLI prints it and exits with status 2).

Outputs in DIR (default ``./<name>-out``): ``<name>.csv`` and ``<name>.npz`` (the
:class:`~passivearm.sim.SimResult`), ``<name>.png`` and ``<name>.svg`` (every logged
coordinate with its reference, the torque and the brake states against time),
``<name>_viewer.html`` (the interactive viewer, :mod:`passivearm.viewer.html`) and
``summary.json`` (the scenario as read, and the metrics), each written atomically.
"""

from passivearm.scenario.build import Scenario, build_arm, load_scenario, parse_scenario
from passivearm.scenario.run import run_scenario, scenario_metrics

__all__ = ["Scenario", "build_arm", "load_scenario", "parse_scenario", "run_scenario",
    "scenario_metrics"]
