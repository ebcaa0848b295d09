"""Per-run random streams (``amrls.utils.rng``)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from amrls.utils.rng import make_states, next_u64, randint, uniform


def draws(state, count=1000):
    return np.array([uniform(state) for _ in range(count)])


def test_make_states_shape_and_dtype():
    states = make_states(42, 5)
    assert states.shape == (5, 4)
    assert states.dtype == np.uint64
    assert all(row.any() for row in states)  # never the all-zero xoshiro state


def test_make_states_is_deterministic_per_seed():
    assert np.array_equal(make_states(42, 5), make_states(42, 5))
    assert not np.array_equal(make_states(42, 5), make_states(43, 5))


def test_subset_with_first_run_gives_the_same_rows():
    full = make_states(7, 10)
    assert np.array_equal(make_states(7, 3, first_run=4), full[4:7])
    assert np.array_equal(make_states(7, 1, first_run=9), full[9:10])
    # The number of runs requested does not change run r's stream.
    assert np.array_equal(make_states(7, 2)[1], make_states(7, 20)[1])


@pytest.mark.parametrize("seed", [0, 1, 12345, 2**32 - 1, 2**32, 2**63 + 11, 2**128 - 1])
@pytest.mark.parametrize("stream", [None, 0, 3, 2**40])
def test_states_are_numpys_seed_sequence_children(seed, stream):
    # make_states hashes all children at once; it must give, word for word, what
    # SeedSequence(seed).spawn(...)[r].generate_state(4, uint64) gives (a 128-bit seed
    # is what an unseeded SeedSequence draws, as the PettingZoo env uses).
    entropy = seed if stream is None else [seed, stream]
    children = np.random.SeedSequence(entropy).spawn(12)
    expected = np.array([child.generate_state(4, dtype=np.uint64) for child in children])
    assert np.array_equal(make_states(seed, 12, stream=stream), expected)
    assert np.array_equal(make_states(seed, 5, first_run=7, stream=stream), expected[7:])


def test_the_last_run_index_is_numpys_too():
    last = 2**32 - 1  # the largest child index one 32-bit spawn-key word holds
    expected = np.random.SeedSequence(9, spawn_key=(last,)).generate_state(4, dtype=np.uint64)
    assert np.array_equal(make_states(9, 1, first_run=last)[0], expected)


@pytest.mark.parametrize("bad", [-1, 1.5, True, "3", None])
def test_bad_seed_is_one_clear_error(bad):
    with pytest.raises(ValueError, match="seed must be an integer"):
        make_states(bad, 2)


def test_bad_stream_and_run_range_are_clear_errors():
    with pytest.raises(ValueError, match="stream must be an integer"):
        make_states(1, 2, stream=-3)
    with pytest.raises(ValueError, match="below 2\\*\\*32"):
        make_states(1, 2, first_run=2**32 - 1)


def test_uniform_is_in_unit_interval_with_mean_one_half():
    u = draws(make_states(1, 1)[0], 20_000)
    assert (u >= 0).all() and (u < 1).all()
    # Mean 1/2 with standard error sqrt(1/12 / 20000) ≈ 0.002; variance 1/12 ≈ 0.0833.
    assert u.mean() == pytest.approx(0.5, abs=0.01)
    assert u.var() == pytest.approx(1 / 12, abs=0.005)


def test_same_state_same_stream():
    a, b = make_states(3, 1)[0], make_states(3, 1)[0]
    assert np.array_equal(draws(a, 50), draws(b, 50))


def test_streams_advance_in_place():
    state = make_states(3, 1)[0]
    before = state.copy()
    next_u64(state)
    assert not np.array_equal(state, before)
    first, second = uniform(state), uniform(state)
    assert first != second


def test_different_runs_draw_different_streams():
    states = make_states(5, 4)
    streams = [draws(states[r], 20) for r in range(4)]
    for r in range(4):
        for s in range(r + 1, 4):
            assert not np.array_equal(streams[r], streams[s])
    # Advancing one run's row leaves the others alone.
    again = make_states(5, 4)
    assert np.array_equal(draws(again[2], 20), streams[2])


def test_randint_covers_its_range_uniformly():
    state = make_states(9, 1)[0]
    values = np.array([randint(state, 5) for _ in range(10_000)])
    assert values.min() == 0 and values.max() == 4
    assert np.bincount(values, minlength=5) / 10_000 == pytest.approx([0.2] * 5, abs=0.02)


MASK64 = 2**64 - 1


def xoshiro256starstar(s):
    """Blackman & Vigna's xoshiro256** on Python integers (exact, masked to 64 bits): the reference stream."""
    def rotl(x, k):
        return ((x << k) | (x >> (64 - k))) & MASK64

    result = rotl(s[1] * 5 & MASK64, 7) * 9 & MASK64
    t = s[1] << 17 & MASK64
    s[2] ^= s[0]
    s[3] ^= s[1]
    s[1] ^= s[2]
    s[0] ^= s[3]
    s[2] ^= t
    s[3] = rotl(s[3], 45)
    return result


def test_the_reference_gives_the_published_first_words():
    state = [1, 2, 3, 4]
    assert [xoshiro256starstar(state) for _ in range(4)] == [11520, 0, 1509978240, 1215971899390074240]


@pytest.mark.parametrize("words", [[1, 2, 3, 4], [MASK64, 2**63 + 1, 0x9E3779B97F4A7C15, 1],
                                   [int(w) for w in make_states(2**63 + 11, 1)[0]]])
def test_next_u64_is_xoshiro256starstar_bit_for_bit(words):
    # The wrapping 64-bit products must give the same words compiled and in pure Python
    # (NUMBA_DISABLE_JIT=1, where they are NumPy uint64 scalars), and without overflow warnings.
    state, reference = np.array(words, dtype=np.uint64), list(words)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        drawn = [int(next_u64(state)) for _ in range(500)]
    assert drawn == [xoshiro256starstar(reference) for _ in range(500)]
    assert [int(w) for w in state] == reference


def test_uniform_and_randint_are_the_top_bits_of_the_stream():
    words = [int(w) for w in make_states(4, 1)[0]]
    state, reference = np.array(words, dtype=np.uint64), list(words)
    for _ in range(200):
        assert uniform(state) == (xoshiro256starstar(reference) >> 11) * 2.0**-53
        assert randint(state, 7) == int((xoshiro256starstar(reference) >> 11) * 2.0**-53 * 7)
