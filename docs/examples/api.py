"""The Python API in one page: run, compare, record, capture.

Covers: ``schemabot.run`` (the figures of ``schemabot run --json`` as a typed result),
overrides of scenario values, the reward curve, ``capture_trace`` for the messages of a run,
and ``arun`` from a coroutine.

Scenario: the random baseline and the paper's best control process (continuous-leaky, with
the bundled model) in the same world, on the same seeds, for a short episode each; then the
actions the motor started in one of them.

Run it with ``python docs/examples/api.py`` (add ``--duration 600`` for the paper's 10 min).
"""

import argparse
import asyncio

import schemabot

SEEDS = (1, 2)  # episodes per controller; the world of a seed is the same for both
DURATION = 30.0  # [s] simulated per episode (the paper's are 600 s)
CONTROLLERS = ("random", "continuous-leaky")  # bundled scenarios


def compare(duration: float) -> dict[str, list[float]]:
    """Accumulated reward [reward·s] of each controller on each seed."""
    rewards: dict[str, list[float]] = {}
    for scenario in CONTROLLERS:
        rewards[scenario] = [schemabot.run(scenario, seed=seed, duration=duration).accumulated_reward for seed in SEEDS]
    return rewards


def actions_of(duration: float) -> list[dict]:
    """The actions the motor started in one continuous-leaky episode (from its message trace)."""
    with schemabot.capture_trace(["motor.action"]) as events:
        schemabot.run(
            "continuous-leaky", seed=SEEDS[0], duration=duration, overrides={"controller.tau_leak": 1.0}
        )  # [s] a slower leak than the bundled 0.5 s
    return [e["payload"] for e in events if e["payload"]["kind"] in ("started", "replaced")]


async def from_a_coroutine(duration: float) -> schemabot.RunResult:
    """``arun`` runs off the caller's loop: other tasks keep going meanwhile."""
    return await schemabot.arun("random", seed=SEEDS[0], duration=duration)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--duration", type=float, default=DURATION, help="simulated seconds per episode")
    duration = parser.parse_args().duration

    for scenario, rewards in compare(duration).items():
        text = ", ".join(f"seed {s}: {r:8.3f}" for s, r in zip(SEEDS, rewards, strict=True))
        print(f"{scenario:<17} accumulated reward [reward·s]  {text}")
    actions = actions_of(duration)
    print(
        f"continuous-leaky (tau_leak 1 s, seed {SEEDS[0]}): {len(actions)} actions started or replacing; "
        f"first p = ({actions[0]['p1']:.3f}, {actions[0]['p2']:.3f})"
        if actions
        else "no action started"
    )
    result = asyncio.run(from_a_coroutine(duration))
    curve = ", ".join(f"{v:.2f}" for v in result.reward_curve[:5])
    print(f"random via arun: {result.outcome}, reward curve at 0..4 s: {curve}")


if __name__ == "__main__":
    main()
