"""The robot's actors and, beside each, the pure math it wraps.

Actors: ``WorldActor`` (world_actor), ``SensorActor`` (sensor), ``SchemaActor`` (schema),
``MotorActor`` (motor), ``RandomController`` (random_controller), ``ForwardSearchPlanner``
(planner), the training explorer and recorders (explorer).  Pure cores: ``dmp``,
``schema_model``, ``perception``, ``leaky``, ``affordance``, ``competition`` (the region
competition the schemas share), ``sample_table``, ``model_file``.  The control processes are
declared beside their actors and found by name through ``control``.  The robot system that
wires them for a scenario is ``robot.wiring.ROBOT_SYSTEM``.

Nothing is imported here, so that importing one module does not pay for all of them.
"""
