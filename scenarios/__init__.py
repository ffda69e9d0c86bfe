"""Bundled scenario files (TOML), installed as package data.

``schemabot scenarios`` lists them; ``schemabot run NAME`` runs one; ``DEFAULT`` is what
``schemabot run`` with no argument runs.
"""

DEFAULT = "continuous-leaky"  # the paper's best control process (§5.1), with the bundled model
