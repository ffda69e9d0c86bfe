"""Per-actor random generators, spawned from the scenario seed.

The runtime gives every actor ``seed`` (the scenario's) and ``seed_key`` (a stable key
derived from its name and restart count); this turns them into a numpy generator.  Keying
by name rather than by spawn order means adding an actor does not change the random
streams of the others.
"""

from __future__ import annotations

import numpy as np


def actor_generator(seed: int, seed_key: tuple[int, ...]) -> np.random.Generator:
    """The generator of one actor: ``SeedSequence(seed, spawn_key=seed_key)`` on PCG64."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=seed_key)))


def actor_seed_sequence(seed: int, seed_key: tuple[int, ...]) -> np.random.SeedSequence:
    return np.random.SeedSequence(seed, spawn_key=seed_key)
