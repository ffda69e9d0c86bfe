"""Seeing the robot think: one frame of the world (``frame``), frame states from a trace
(``state``), the live and replay page (``server``, ``static/``) and the CLI (``commands``).

Nothing is imported here, so that importing one module does not pay for all of them
(``frame`` needs matplotlib, ``server`` needs websockets).
"""
