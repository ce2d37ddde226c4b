"""Seeded random streams: one independent, reproducible numpy Generator per named
process (a sensor's noise term, the ocean current, a campaign run), derived from one
seed: ``SeedSequence(seed, spawn_key=(crc32(name), ...))``, PCG64. The same (seed,
names) always gives the same stream in every process, and adding a stream does not
change the others (the key comes from the names, not from the order of the calls)."""
from __future__ import annotations

import zlib
from numbers import Integral

import numpy as np


def stable_hash(name: str) -> int:
    """A hash of ``name`` that is the same in every process (zlib.crc32)."""
    return zlib.crc32(name.encode('utf-8'))


def check_seed(seed) -> int:
    if not isinstance(seed, Integral) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f'seed must be an integer >= 0, got {seed!r}')
    return int(seed)


def make_rng(seed: int, *names: str) -> np.random.Generator:
    """The random stream of (seed, names...): independent of every other name path."""
    ss = np.random.SeedSequence(check_seed(seed), spawn_key=tuple(stable_hash(n) for n in names))
    return np.random.Generator(np.random.PCG64(ss))
