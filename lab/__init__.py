"""The laboratory: experiments over many seeds — specs, engines (a local process pool, Dask),
statistics, reports and figures.

It imports :mod:`runtime` and is never imported by it; ``schemabot experiment`` and
``schemabot report`` reach the command line through the ``schemabot.commands`` entry points.
``import lab`` loads neither numpy, scipy nor matplotlib: :mod:`lab.report` and
:mod:`lab.stats` load them when a report is written.
"""

from lab.experiment import ExperimentFailed, ExperimentOptions, ExperimentResult, run_experiment
from lab.spec import ExperimentSpec, load_experiment

__all__ = [
    "ExperimentFailed",
    "ExperimentOptions",
    "ExperimentResult",
    "ExperimentSpec",
    "load_experiment",
    "run_experiment",
]
