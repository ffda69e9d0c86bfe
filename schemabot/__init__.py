"""schemabot from Python: run a scenario, train models, run an experiment, watch the trace.

The public face of the project (DESIGN.md): a few documented functions re-exported from the
layers.  Nothing inside the project imports this package.

    import schemabot
    result = schemabot.run("random", seed=3, duration=20)    # a RunResult, as `schemabot run --json`
    result.accumulated_reward, result.reward_curve[:5]
    result = await schemabot.arun("continuous-leaky", seed=3) # from a coroutine
    scenario = schemabot.load_scenario("continuous-leaky", {"controller.tau_leak": 1.0})
    with schemabot.capture_trace(["motor.action"]) as events:
        schemabot.run(scenario, duration=10)

``run`` also works where an event loop is already running (a Jupyter notebook).  With
Gymnasium installed (``pip install 'schemabot[gym]'``), ``import schemabot`` registers the
environment ``schemabot/Forage-v0`` (see :mod:`schemabot.env` and docs/api.md).
"""

from importlib.metadata import PackageNotFoundError, version

from runtime import InputError, RunFailed, Scenario, ScenarioError, capture_trace, load_scenario
from schemabot.episode import RunResult, arun, run
from schemabot.experiments import experiment
from schemabot.models import train

try:  # the Gymnasium environment, when the [gym] extra is installed
    from schemabot.env import register_environments
except ModuleNotFoundError as missing:
    if missing.name != "gymnasium":
        raise
else:
    register_environments()

try:
    __version__ = version("schemabot")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "InputError",
    "RunFailed",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "__version__",
    "arun",
    "capture_trace",
    "experiment",
    "load_scenario",
    "run",
    "train",
]
