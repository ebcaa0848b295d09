"""Per-run random streams that numba can carry through ``prange``.

numba's ``np.random`` keeps one state per *thread*, so results would depend on
how runs are spread over threads. Instead every run carries its own
xoshiro256** state (four uint64 words) in a row of a ``(R, 4)`` array; the
states come from ``numpy.random.SeedSequence(seed).spawn(R)``, so run ``r`` of
seed ``S`` draws the same numbers whatever the number of jobs.

The children's states are computed for all runs at once: NumPy builds one
Python ``SeedSequence`` object per child and then hashes its state out, about
25 µs per run, which was most of the setup of a short batch (0.6 ms of a
30 ms benchmark call). :func:`make_states` applies the same hash
(``numpy/random/bit_generator.pyx``: ``mix_entropy`` and ``generate_state``,
O'Neill's ``seed_seq_fe``) to every child in one compiled loop, on 32-bit
words held in uint64 and masked (numba widens uint32 products); it takes
about 16 µs for 20 runs. ``tests/test_rng.py`` checks it word for word
against ``SeedSequence`` itself.
"""

from __future__ import annotations

import numpy as np
from amrls.utils.jit import kernel


# SeedSequence's hash constants (numpy/random/bit_generator.pyx); its pool is 4 words.
_INIT_A, _MULT_A = 0x43B0D7E5, 0x931E8875
_INIT_B, _MULT_B = 0x8B51F9DD, 0x58F38DED
_MIX_MULT_L, _MIX_MULT_R = 0xCA01F9DD, 0x4973F715
_XSHIFT = 16
_POOL_SIZE = 4
_MASK32 = 0xFFFFFFFF


def _uint32_words(value: int) -> list[int]:
    """NumPy's ``_int_to_uint32_array``: the little-endian 32-bit words of a non-negative int (``[0]`` for 0)."""
    words = [value & _MASK32]
    value >>= 32
    while value:
        words.append(value & _MASK32)
        value >>= 32
    return words


@kernel
def _hashmix(value, hash_const, multiplier):
    """SeedSequence's ``hashmix`` on 32-bit words held in uint64; returns ``(hashed value, next hash constant)``.

    ``mix_entropy`` advances the constant by ``_MULT_A``, ``generate_state`` by ``_MULT_B``.
    """
    value = (value ^ hash_const) & np.uint64(_MASK32)
    hash_const = (hash_const * np.uint64(multiplier)) & np.uint64(_MASK32)
    value = (value * hash_const) & np.uint64(_MASK32)
    return value ^ (value >> np.uint64(_XSHIFT)), hash_const


@kernel(wraparound=True)
def _mix(x, y):
    """SeedSequence's ``mix`` of two 32-bit words held in uint64."""
    result = (np.uint64(_MIX_MULT_L) * x - np.uint64(_MIX_MULT_R) * y) & np.uint64(_MASK32)
    return result ^ (result >> np.uint64(_XSHIFT))


@kernel
def _spawned_states(run_words, first_child, pool, out):
    """Row ``r`` of ``out``: ``generate_state(4, uint64)`` of child ``first_child + r`` of the SeedSequence of
    ``run_words`` (its entropy words, already padded to the pool size). ``pool`` is a scratch array of 4."""
    n_words = run_words.shape[0] + 1  # the run entropy, then the child's spawn key (one word below 2**32)
    for r in range(out.shape[0]):
        child = np.uint64(first_child + r)
        hash_const = np.uint64(_INIT_A)
        for i in range(_POOL_SIZE):  # mix_entropy
            pool[i], hash_const = _hashmix(run_words[i], hash_const, _MULT_A)
        for src in range(_POOL_SIZE):
            for dst in range(_POOL_SIZE):
                if src != dst:
                    hashed, hash_const = _hashmix(pool[src], hash_const, _MULT_A)
                    pool[dst] = _mix(pool[dst], hashed)
        for src in range(_POOL_SIZE, n_words):
            word = run_words[src] if src < run_words.shape[0] else child
            for dst in range(_POOL_SIZE):
                hashed, hash_const = _hashmix(word, hash_const, _MULT_A)
                pool[dst] = _mix(pool[dst], hashed)
        hash_const = np.uint64(_INIT_B)  # generate_state: 8 words, little-endian pairs
        for i in range(4):
            halves = np.uint64(0)
            for half in range(2):
                value, hash_const = _hashmix(pool[(2 * i + half) % _POOL_SIZE], hash_const, _MULT_B)
                halves |= value << np.uint64(32 * half)
            out[r, i] = halves


def make_states(seed: int, n_runs: int, first_run: int = 0, stream: int | None = None) -> np.ndarray:
    """Return a ``(n_runs, 4)`` uint64 array: the streams of runs ``first_run ..``.

    Run ``r`` always gets child ``r`` of ``SeedSequence(seed)`` — or of
    ``SeedSequence([seed, stream])`` when a ``stream`` (e.g. an experiment's
    condition index) is given, so conditions never share streams whatever the
    seeds — and a subset of runs (a resumed or distributed experiment)
    reproduces the same streams.
    """
    if n_runs < 0 or first_run < 0:
        raise ValueError(f"n_runs and first_run must be ≥ 0, got {n_runs} and {first_run}")
    if first_run + n_runs > 1 << 32:
        raise ValueError(f"run indices must stay below 2**32, got runs up to {first_run + n_runs - 1}")
    for name, value in (("seed", seed), ("stream", 0 if stream is None else stream)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{name} must be an integer ≥ 0, got {value!r}")
    words = [w for value in ([seed] if stream is None else [seed, stream]) for w in _uint32_words(int(value))]
    words += [0] * (_POOL_SIZE - len(words))  # a spawned child pads its run entropy to the pool size
    states = np.empty((n_runs, 4), dtype=np.uint64)
    _spawned_states(np.array(words, dtype=np.uint64), first_run, np.empty(_POOL_SIZE, dtype=np.uint64), states)
    states[~states.any(axis=1), 0] = 1  # xoshiro must not start from the all-zero state
    return states


@kernel
def _rotl(x, k):
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@kernel(wraparound=True)
def next_u64(state):
    """Advance one xoshiro256** stream (a length-4 uint64 view) and return 64 bits."""
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    result = _rotl(s1 * np.uint64(5), 7) * np.uint64(9)
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 45)
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3
    return result


@kernel
def uniform(state):
    """A float in [0, 1) with 53 random bits."""
    return float(next_u64(state) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@kernel
def randint(state, n):
    """An integer uniform in ``0 .. n-1`` (n small, so the modulo bias is negligible: < n / 2**53)."""
    return int(uniform(state) * n)
