"""Bundled scenario files (TOML), installed as package data.

``schemabot scenarios`` lists them; ``schemabot run NAME`` runs one; ``DEFAULT`` is what
``schemabot run`` with no argument runs.
"""

DEFAULT = "random"
