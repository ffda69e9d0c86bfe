"""Learned baselines for the schema controller: trained policies as files, and how they are made.

* :mod:`baselines.policy` — a trained policy as a JSON file, evaluated in NumPy (no learning library);
* :mod:`baselines.controller` — the ``policy`` control process: such a file drives the robot, through
  the same episode machinery as every other control process (``schemabot run``, experiments);
* :mod:`baselines.trainers` — the trainers an experiment's ``train`` tables name (``ppo``, ``sac``:
  skrl on JAX, the ``[rl]`` extra; ``cma-es``: the ``cma`` package), in ``schemabot/Forage-v0``.

A tool package beside the layers (DESIGN.md): it imports runtime, actors and lab's trainer
declaration; nothing in those imports it (entry points find it).  docs/rl.md has the experiment.
"""

from baselines.policy import FORMAT, Layer, Policy, load_policy, save_policy

__all__ = ["FORMAT", "Layer", "Policy", "load_policy", "save_policy"]
