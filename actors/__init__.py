"""The robot's actors and, beside each, the pure math it wraps.

Actors: ``WorldActor`` (world_actor), ``SensorActor`` (sensor), ``SchemaActor`` (schema),
``MotorActor`` (motor), ``RandomController`` (random_controller), ``ForwardSearchPlanner``
(planner), the training explorer and recorders (explorer).  Pure cores: ``dmp``,
``schema_model``, ``perception``, ``leaky``, ``affordance``, ``competition`` (the region
competition the schemas share), ``region_grid``, ``sample_table``.  What a modality and a control
process are: ``modality``, ``control``; the paper's modalities are declared in ``perception``,
the bundled processes beside their actors, and ``registry`` finds them all by name.  The robot
system that wires them for a scenario is ``robot.ROBOT_SYSTEM``; training them is ``learning``.

Nothing is imported here, so that importing one module does not pay for all of them.
"""
