"""SAC's replay memory per step: skrl's ``RandomMemory`` against ours (:class:`baselines.skrl_agents.ReplayMemory`).

A SAC step stores one transition (the five tensors skrl's SAC creates for this environment:
observations and next observations, 12 wide; actions, 2; rewards, 1; terminated, int8) and
samples one batch of 256 (skrl's draw of the indexes, ``np.random.permutation``, then a gather
per tensor).  Both memories are allocated at a training's size — one row per step of the
budget — and filled to ``--filled`` of it first.  They are timed in alternated passes of
``--steps`` steps each, so that both meet the same load, and timed in CPU time (the process's,
all its threads: what a training pays, not the wait for a busy core); the line per size gives
the median CPU ms per step of each and their ratio (skrl's over ours), and how much of it is the index draw, which
both share (timed alone in each pass, from as many rows as the memories hold).

    python -m benchmarks.replay_memory [--rows 15000 150000] [--steps 300] [--passes 6] [--filled 0.5]

Needs the ``[rl]`` extra.  About a minute with the defaults.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from typing import Any

import numpy as np

from benchmarks import refuse, require_at_least

PROG = "python -m benchmarks.replay_memory"
WIDTHS = {"observations": 12, "next_observations": 12, "actions": 2, "rewards": 1, "terminated": 1}
BATCH = 256  # SACSettings.batch_size


def filled_memory(kind: type, rows: int, filled: float) -> Any:
    import jax.numpy as jnp

    memory = kind(memory_size=rows, num_envs=1)
    for name, width in WIDTHS.items():
        memory.create_tensor(name=name, size=width, dtype=jnp.int8 if name == "terminated" else jnp.float32)
    memory.memory_index = int(rows * filled)  # the rows before it hold NaN: their values do not matter here
    return memory


def transition(rng: np.random.Generator) -> dict[str, np.ndarray]:
    rows: dict[str, np.ndarray] = {n: rng.normal(size=(1, w)).astype(np.float32) for n, w in WIDTHS.items()}
    rows["terminated"] = rows["terminated"] > 2.0  # a bool, as the environment's
    return rows


def time_steps(memory: Any, steps: int, rng: np.random.Generator) -> float:
    """[ms] of CPU per step of ``steps`` stores and batch samples, the results waited for."""
    import jax

    names = list(WIDTHS)
    samples = [transition(rng) for _ in range(steps)]
    start = time.process_time()
    for sample in samples:
        memory.add_samples(**sample)
        jax.block_until_ready(memory.sample(names=names, batch_size=BATCH)[0])
    return (time.process_time() - start) / steps * 1e3


def time_draws(rows: int, steps: int) -> float:
    """[ms] of CPU per step of skrl's index draw alone (``RandomMemory.sample`` without replacement) from ``rows``."""
    start = time.process_time()
    for _ in range(steps):
        np.random.permutation(rows)[:BATCH]
    return (time.process_time() - start) / steps * 1e3


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows", type=int, nargs="+", default=[15000, 150000], help="memory sizes (a budget)")
    parser.add_argument("--steps", type=int, default=300, help="steps per timed pass")
    parser.add_argument("--passes", type=int, default=6, help="timed passes of each memory, alternated")
    parser.add_argument("--filled", type=float, default=0.5, help="fraction of the rows filled before timing")
    args = parser.parse_args(argv)
    require_at_least(PROG, 1, steps=args.steps, passes=args.passes)
    require_at_least(PROG, BATCH + args.steps, rows=min(args.rows))
    if not 0.0 <= args.filled <= 1.0 - args.steps / min(args.rows):
        refuse(PROG, f"--filled must leave room for --steps rows in the smallest memory, got {args.filled:g}")
    try:
        from skrl.memories.jax import RandomMemory

        from baselines.skrl_agents import ReplayMemory
    except ImportError as exc:
        refuse(PROG, f"needs the [rl] extra (pip install -e '.[rl]'): {exc}")
    np.random.seed(0)
    print(f"{'rows':>8}  {'skrl ms/step':>12}  {'ours ms/step':>12}  {'skrl / ours':>11}  {'index draw ms':>13}")
    for rows in args.rows:
        memories = {kind: filled_memory(kind, rows, args.filled) for kind in (RandomMemory, ReplayMemory)}
        for memory in memories.values():  # compile the jitted store and gather first
            time_steps(memory, 2, np.random.default_rng(0))
        timings: dict[type, list[float]] = {kind: [] for kind in memories}
        draws = []
        for i in range(args.passes):
            order = list(memories) if i % 2 == 0 else list(memories)[::-1]
            for kind in order:
                memories[kind].memory_index = int(rows * args.filled)
                timings[kind].append(time_steps(memories[kind], args.steps, np.random.default_rng(i)))
            draws.append(time_draws(len(memories[RandomMemory]), args.steps))
        theirs, ours = (statistics.median(timings[kind]) for kind in (RandomMemory, ReplayMemory))
        draw = statistics.median(draws)
        print(f"{rows:>8}  {theirs:>12.2f}  {ours:>12.2f}  {theirs / ours:>10.1f}×  {draw:>13.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
