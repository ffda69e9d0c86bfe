"""Offline learning of the schema models (paper §4.5): fitting, training runs, model files.

``fitting`` (least squares per schema, the held-out quality report), ``training`` (the training
run: the explorer and recorders of :mod:`actors.explorer` until every schema is full, then the
fit), ``sharded_training`` (the regions split among parallel trainings), ``model_file`` (the
versioned file format), ``model_lookup`` (which model a scenario names, checked against it) and
``train_command`` (``schemabot train`` and ``schemabot models``).

Nothing is imported here, so that importing one module does not pay for all of them.
"""
