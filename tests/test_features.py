"""Feature maps (``amrls.features``): hand-computed indices for every encoder, the dispatcher, validation.

Conventions under test (docs/features.md):
* boxes: ``box = i_x + 3·i_ẋ + 9·i_θ + 54·i_θ̇`` as pole.c's ``get_box``; 0 active
  features outside the boxes (failure);
* grid: row-major flat cell index of an ``N_p``-per-dimension grid, clipped;
* tiles: tiling t has ``N_p + 1`` tiles per dimension and tile coordinate
  ``floor(u + t/N_t)`` with ``u`` the position in tile widths; index
  ``t·(N_p+1)^d + flat``;
* hashed tiles: tiles3's coordinates ``(floor(x·scale·N_t) + t·(2j+1)) // N_t``, hashed;
* cmac: Albus's m_n layers over uniform sections (the cells of the tiles), conceptual address
  ``K = index + 1`` hashed by ``H(K) = fix(m·((F/w)·K mod 1))``, F the integer nearest (√5−1)/2·w.
"""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

from amrls.features import (
    BOXES,
    CMAC,
    SECTIONS,
    GRID,
    HASHED_TILES,
    KIND_CODES,
    TABULAR,
    TILES,
    FeatureMap,
    boxes_162,
    cmac,
    cmac_collisions,
    compile_feature_maps,
    encode,
    feature_map_for_box,
    hashed_tiles,
    tabular,
    tile_code,
    uniform_grid,
)
from amrls.features import encoders as enc

DEG = math.pi / 180.0


def out_buffer(n: int = 16) -> np.ndarray:
    return np.full(n, -7, dtype=np.int64)


def box(x, x_dot, theta, theta_dot) -> int | None:
    out = out_buffer()
    count = boxes_162(float(x), float(x_dot), float(theta), float(theta_dot), out)
    assert count in (0, 1)
    return int(out[0]) if count else None


# -- Barto's boxes ------------------------------------------------------------------------------
class TestBoxes:
    def test_zero_state(self):
        # x = 0 → i_x 1; ẋ = 0 → 1 (+3); θ = 0 is not < 0 but < 1° → i_θ 3 (+27); θ̇ = 0 → 1 (+54).
        assert box(0, 0, 0, 0) == 1 + 3 + 27 + 54 == 85

    def test_worked_states(self):
        # x 1.0 > 0.8 → 2; ẋ −0.6 < −0.5 → 0; θ 0.05 rad = 2.86° ∈ [1°, 6°) → 4 (+36); θ̇ −1.0 < −0.8727 → 0.
        assert box(1.0, -0.6, 0.05, -1.0) == 2 + 0 + 36 + 0 == 38
        # x −1.0 → 0; ẋ 0.2 → 1 (+3); θ −0.03 rad = −1.72° ∈ [−6°, −1°) → 1 (+9); θ̇ 0.9 ≥ 0.8727 → 2 (+108).
        assert box(-1.0, 0.2, -0.03, 0.9) == 0 + 3 + 9 + 108 == 120
        # x 0.5 → 1; ẋ 0.7 → 2 (+6); θ −0.15 rad = −8.6° < −6° → 0; θ̇ 0.3 → 1 (+54).
        assert box(0.5, 0.7, -0.15, 0.3) == 1 + 6 + 0 + 54 == 61
        # θ −0.01 rad = −0.57° ∈ [−1°, 0) → 2 (+18); θ 0.15 rad = 8.6° ≥ 6° → 5 (+45).
        assert box(0, 0, -0.01, 0) == 1 + 3 + 18 + 54 == 76
        assert box(0, 0, 0.15, 0) == 1 + 3 + 45 + 54 == 103

    def test_corners(self):
        # The failure limits themselves are inside (pole.c fails on x < −2.4 or x > 2.4, likewise θ).
        # 12° written as Gymnasium's CartPole does (12·2π/360; 12·π/180 is one ulp larger).
        twelve = 12 * 2 * math.pi / 360
        assert box(-2.4, -1.0, -twelve, -2.0) == 0
        assert box(2.4, 1.0, twelve, 2.0) == 2 + 6 + 45 + 108 == 161
        assert box(0, 0, math.nextafter(twelve, 1), 0) is None

    def test_boundaries_are_closed_below(self):
        # pole.c tests "<": every boundary value belongs to the interval above it.
        assert box(-0.8, 0, 0, 0) == 85  # not < −0.8 → i_x 1
        assert box(0.8, 0, 0, 0) == 86  # not < 0.8 → i_x 2
        assert box(0, -0.5, 0, 0) == 85  # i_ẋ 1
        assert box(0, 0.5, 0, 0) == 88  # i_ẋ 2 (+6)
        assert box(0, 0, -6 * DEG, 0) == 1 + 3 + 9 + 54  # i_θ 1
        assert box(0, 0, -1 * DEG, 0) == 1 + 3 + 18 + 54  # i_θ 2
        assert box(0, 0, 1 * DEG, 0) == 1 + 3 + 36 + 54  # i_θ 4
        assert box(0, 0, 6 * DEG, 0) == 1 + 3 + 45 + 54  # i_θ 5
        assert box(0, 0, 0, -50 * DEG) == 1 + 3 + 27 + 54  # i_θ̇ 1
        assert box(0, 0, 0, 50 * DEG) == 1 + 3 + 27 + 108  # i_θ̇ 2
        assert box(0, 0, -1e-12, 0) == 76  # just below 0 → i_θ 2

    def test_failure_region_has_no_active_feature(self):
        for state in [(2.41, 0, 0, 0), (-2.41, 0, 0, 0), (0, 0, 12.01 * DEG, 0), (0, 0, -0.21, 0),
                      (3, 5, 1, 5), (math.nan, 0, 0, 0), (0, math.nan, 0, 0), (0, 0, 0, math.nan),
                      (math.inf, 0, 0, 0)]:
            assert box(*state) is None, state
        # Unbounded velocities are legitimate: they are in the outer velocity boxes.
        assert box(0, math.inf, 0, -math.inf) == 1 + 6 + 27 + 0

    def test_every_box_once(self):
        xs, x_dots = (-1.5, 0.0, 1.5), (-1.0, 0.0, 1.0)
        thetas = (-9 * DEG, -3 * DEG, -0.5 * DEG, 0.5 * DEG, 3 * DEG, 9 * DEG)
        theta_dots = (-1.0, 0.0, 1.0)
        seen = {}
        for l, td in enumerate(theta_dots):
            for k, th in enumerate(thetas):
                for j, xd in enumerate(x_dots):
                    for i, x in enumerate(xs):
                        seen[(i, j, k, l)] = box(x, xd, th, td)
        assert all(b == i + 3 * j + 9 * k + 54 * l for (i, j, k, l), b in seen.items())
        assert sorted(seen.values()) == list(range(162))

    def test_failure_agrees_with_gymnasium_termination(self):
        env = gym.make("CartPole-v1")
        rng = np.random.default_rng(3)
        checked = 0
        for episode in range(20):
            env.reset(seed=episode)
            terminated = truncated = False
            while not (terminated or truncated):
                _, _, terminated, truncated, _ = env.step(int(rng.integers(2)))
                state = np.asarray(env.unwrapped.state, dtype=np.float64)
                assert (box(*state) is None) == terminated
                checked += 1
        assert checked > 100

    def test_feature_map(self):
        fm = FeatureMap.boxes()
        assert (fm.n_features, fm.n_active, fm.dim) == (162, 1, 4)
        assert fm.encode([0, 0, 0, 0]).tolist() == [85]
        assert fm.encode(np.array([3.0, 0, 0, 0], dtype=np.float32)).size == 0  # failure: no features


# -- tabular ------------------------------------------------------------------------------------
def test_tabular():
    out = out_buffer()
    assert tabular(3.0, 10, out) == 1 and out[0] == 3
    assert tabular(10.0, 10, out) == 0
    assert tabular(-1.0, 10, out) == 0
    assert tabular(2.5, 10, out) == 0
    assert tabular(math.nan, 10, out) == 0
    fm = FeatureMap.tabular(10)
    assert fm.encode(7).tolist() == [7] and fm.encode(np.int64(0)).tolist() == [0]
    assert (fm.n_features, fm.n_active) == (10, 1)
    with pytest.raises(ValueError, match="outside 0..9"):
        fm.encode(10)
    with pytest.raises(ValueError, match="not a state index"):
        fm.encode(1.5)


# -- uniform grid -------------------------------------------------------------------------------
class TestGrid:
    low, high = np.array([0.0, 0.0]), np.array([1.0, 2.0])

    def cell(self, *obs, n_partitions=4):
        out = out_buffer()
        assert uniform_grid(np.array(obs, dtype=np.float64), self.low, self.high, n_partitions, out) == 1
        return int(out[0])

    def test_hand_computed(self):
        # 4 × 4 cells of 0.25 × 0.5; index = 4·c_0 + c_1.
        assert self.cell(0.3, 1.1) == 1 * 4 + 2  # c = (floor 1.2, floor 2.2)
        assert self.cell(0.0, 0.0) == 0
        assert self.cell(0.25, 0.5) == 1 * 4 + 1  # boundaries belong to the cell above
        assert self.cell(0.99, 0.1) == 3 * 4 + 0
        assert self.cell(1.0, 2.0) == 15  # the upper bound is in the last cell

    def test_clipped_at_the_bounds(self):
        assert self.cell(-5.0, 9.0) == 0 * 4 + 3
        assert self.cell(math.inf, -math.inf) == 3 * 4 + 0

    def test_matches_numpy(self):
        rng = np.random.default_rng(0)
        for obs in rng.uniform(-0.5, 2.5, size=(500, 2)):
            c = np.clip(np.floor((obs - self.low) / (self.high - self.low) * 3), 0, 2).astype(int)
            assert self.cell(*obs, n_partitions=3) == np.ravel_multi_index(tuple(c), (3, 3))

    def test_nan_gives_nothing(self):
        assert uniform_grid(np.array([math.nan, 0.0]), self.low, self.high, 4, out_buffer()) == 0
        with pytest.raises(ValueError, match="NaN"):
            FeatureMap.grid(self.low, self.high, 4).encode([math.nan, 0.0])

    def test_feature_map(self):
        fm = FeatureMap.grid([0, 0], [1, 2], 4)
        assert (fm.n_features, fm.n_active) == (16, 1)
        assert fm.encode([0.3, 1.1]).tolist() == [6]


# -- tile coding --------------------------------------------------------------------------------
def tiles(obs, low, high, n_tilings, n_partitions) -> list[int]:
    out = out_buffer(max(16, n_tilings))
    count = tile_code(np.array(obs, dtype=np.float64), np.array(low, dtype=np.float64),
                      np.array(high, dtype=np.float64), n_tilings, n_partitions, out)
    assert count == n_tilings
    return out[:count].tolist()


class TestTiles:
    def test_one_dimension_by_hand(self):
        # [0, 1], N_p = 2 (tile width 0.5, u = 2x), N_t = 2: tiling 0 has c = floor(2x), tiling 1
        # c = floor(2x + 1/2) (its boundaries at x = 0.25, 0.75); 3 tiles per tiling, index = 3t + c.
        t = lambda x: tiles([x], [0.0], [1.0], 2, 2)  # noqa: E731
        assert t(0.0) == [0, 3]
        assert t(0.1) == [0, 3]  # u 0.2: floor 0.2, floor 0.7
        assert t(0.25) == [0, 4]  # floor 0.5, floor 1.0
        assert t(0.3) == [0, 4]  # floor 0.6, floor 1.1
        assert t(0.5) == [1, 4]  # floor 1.0, floor 1.5
        assert t(0.75) == [1, 5]  # floor 1.5, floor 2.0
        assert t(0.8) == [1, 5]  # floor 1.6, floor 2.1
        assert t(1.0) == [2, 5]  # the upper bound: tiling 0's extra tile, floor 2.5
        assert t(-3.0) == t(0.0) and t(7.0) == t(1.0)  # clipped

    def test_two_dimensions_by_hand(self):
        # [0, 1]², N_p = 2, N_t = 4: 9 tiles per tiling, 36 features. obs (0.3, 0.6) → u = (0.6, 1.2).
        # t = 0, offset 0:    (0.6, 1.2)  → (0, 1) → 0·9 + 0·3 + 1 = 1
        # t = 1, offset 1/4:  (0.85, 1.45) → (0, 1) → 9 + 1 = 10
        # t = 2, offset 1/2:  (1.1, 1.7)  → (1, 1) → 18 + 3 + 1 = 22
        # t = 3, offset 3/4:  (1.35, 1.95) → (1, 1) → 27 + 4 = 31
        assert tiles([0.3, 0.6], [0, 0], [1, 1], 4, 2) == [1, 10, 22, 31]
        # obs (1, 0) → u = (2, 0): c_0 = 2 in every tiling, c_1 = 0 → t·9 + 6.
        assert tiles([1.0, 0.0], [0, 0], [1, 1], 4, 2) == [6, 15, 24, 33]

    def test_asymmetric_offsets_by_hand(self):
        # tiles3's offsets: tiling t shifted by (t·(2j + 1) mod N_t)/N_t in dimension j. [0, 1]², N_p = 2,
        # N_t = 4 (9 tiles per tiling), obs (0, 0.75) → u = (0, 1.5); offsets (t/4, (3t mod 4)/4):
        # t = 0: (0, 0)      → (0, 1.5)   → (0, 1) → 1
        # t = 1: (1/4, 3/4)  → (0.25, 2.25) → (0, 2) → 9 + 2 = 11   (uniform: (0.25, 1.75) → 10)
        # t = 2: (1/2, 1/2)  → (0.5, 2.0)  → (0, 2) → 18 + 2 = 20   (uniform: the same)
        # t = 3: (3/4, 1/4)  → (0.75, 1.75) → (0, 1) → 27 + 1 = 28  (uniform: (0.75, 2.25) → 29)
        fmap = FeatureMap.tiles([0, 0], [1, 1], 2, 4, offsets="asymmetric")
        uniform = FeatureMap.tiles([0, 0], [1, 1], 2, 4)
        assert list(fmap.encode([0.0, 0.75])) == [1, 11, 20, 28]
        assert list(uniform.encode([0.0, 0.75])) == [1, 10, 20, 29]
        # The compiled dispatcher agrees with the Python path, and the sizes are the uniform map's.
        ints, floats = fmap.param_arrays()
        out = np.zeros(4, dtype=np.int64)
        assert enc.encode(enc.TILES, ints, floats, np.array([0.0, 0.75]), out) == 4 and list(out) == [1, 11, 20, 28]
        assert fmap.n_features == uniform.n_features and fmap.n_active == uniform.n_active

    def test_uniform_offsets_are_the_default_and_described_as_before(self):
        default = FeatureMap.tiles([0, 0], [1, 1], 2, 4)
        assert FeatureMap.tiles([0, 0], [1, 1], 2, 4, offsets="uniform") == default
        assert "offsets" not in default.to_dict()
        asym = FeatureMap.tiles([0, 0], [1, 1], 2, 4, offsets="asymmetric")
        assert FeatureMap.from_dict(asym.to_dict()) == asym
        with pytest.raises(ValueError, match="unknown tile offsets 'diagonal'"):
            FeatureMap.tiles([0], [1], 2, 4, offsets="diagonal")
        with pytest.raises(ValueError, match="offsets are a setting of tiles maps"):
            FeatureMap("grid", low=(0.0,), high=(1.0,), n_partitions=2, offsets="asymmetric")

    def test_offsets(self):
        # [0, 4], N_p = 4 (unit tiles), N_t = 4: tiling t's boundaries sit at k − t/4, so crossing
        # x = k − t/4 changes the tile of tiling t and of no other tiling.
        for k in (1, 2, 3):
            for t in range(4):
                x = k - t / 4
                before, after = tiles([x - 0.01], [0], [4], 4, 4), tiles([x + 0.01], [0], [4], 4, 4)
                changed = [i for i in range(4) if before[i] != after[i]]
                assert changed == [t], (k, t)
                assert after[t] == before[t] + 1

    def test_one_feature_per_tiling(self):
        rng = np.random.default_rng(1)
        n_tilings, n_partitions = 10, 9
        per_tiling = (n_partitions + 1) ** 2
        fm = FeatureMap.tiles([-1.2, -0.07], [0.6, 0.07], n_partitions, n_tilings)
        assert (fm.n_features, fm.n_active) == (n_tilings * per_tiling, n_tilings) == (1000, 10)
        for obs in rng.uniform([-1.5, -0.1], [0.8, 0.1], size=(300, 2)):
            active = fm.encode(obs)
            assert active.size == n_tilings
            assert [int(f) // per_tiling for f in active] == list(range(n_tilings))
            assert active.min() >= 0 and active.max() < fm.n_features

    def test_sharing_falls_with_distance(self):
        # 1-D, interior points: moving by j/N_t of a tile width crosses exactly j tilings' boundaries.
        n_tilings = 8
        for u in (1.013, 2.5001, 3.37):
            base = set(tiles([u], [0], [6], n_tilings, 6))
            for j in range(n_tilings + 1):
                other = set(tiles([u + j / n_tilings], [0], [6], n_tilings, 6))
                assert len(base & other) == n_tilings - j

    def test_neighbours_share_most_far_points_none(self):
        fm = FeatureMap.tiles([-1.2, -0.07], [0.6, 0.07], 9, 10)
        width = np.array([1.8, 0.14]) / 9
        rng = np.random.default_rng(2)
        for obs in rng.uniform([-1.1, -0.06], [0.5, 0.06], size=(200, 2)):
            near = obs + width * rng.uniform(-0.05, 0.05, size=2)  # < 1/N_t of a tile in each dimension
            far = obs + width * np.array([1.01 * rng.choice([-1, 1]), 0.0])
            a = set(fm.encode(obs))
            assert len(a & set(fm.encode(near))) >= 8  # each dimension crosses at most one tiling's boundary
            if -1.2 <= far[0] <= 0.6:
                assert not a & set(fm.encode(far))


# -- hashed tiles -------------------------------------------------------------------------------
def tiles3_coordinates(obs, scale, n_tilings):
    """tiles3's ``tiles`` coordinate lists (before hashing), in plain Python."""
    q = [math.floor(x * s * n_tilings) for x, s in zip(obs, scale)]
    return [tuple([t] + [(qj + t * (2 * j + 1)) // n_tilings for j, qj in enumerate(q)]) for t in range(n_tilings)]


def hashed(obs, scale, n_tilings, table_size):
    out = out_buffer(max(16, n_tilings))
    count = hashed_tiles(np.array(obs, dtype=np.float64), np.array(scale, dtype=np.float64), n_tilings, table_size, out)
    assert count == n_tilings
    return out[:count].tolist()


class TestHashedTiles:
    def test_in_range_and_deterministic(self):
        rng = np.random.default_rng(4)
        for table_size in (1, 7, 512, 4096, 2**31 - 1):
            for obs in rng.normal(0, 1e3, size=(300, 3)):
                a = hashed(obs, [1.0, 10.0, 0.01], 8, table_size)
                assert all(0 <= f < table_size for f in a)
                assert a == hashed(obs, [1.0, 10.0, 0.01], 8, table_size)
        # Extreme but finite values are clipped to representable tile coordinates.
        assert all(0 <= f < 100 for f in hashed([1e200, -1e200], [1e10, 1e10], 4, 100))

    def test_pinned_values(self):
        # The hash is fixed: a change here changes every saved hashed-tiles agent.
        assert hashed([-0.5, 0.01], [8 / 1.8, 8 / 0.14], 8, 4096) == [3973, 1258, 1538, 2605, 3786, 1740, 1949, 733]

    def test_same_tile_same_index_as_tiles3_coordinates(self):
        rng = np.random.default_rng(5)
        scale, n_tilings, table_size = [2.0, 3.0], 4, 2**30
        points = rng.uniform(-3, 3, size=(400, 2))
        coords = [tiles3_coordinates(p, scale, n_tilings) for p in points]
        index = [hashed(p, scale, n_tilings, table_size) for p in points]
        same = differ = 0
        for a in range(len(points)):
            for b in range(a + 1, min(a + 40, len(points))):
                for t in range(n_tilings):
                    if coords[a][t] == coords[b][t]:
                        assert index[a][t] == index[b][t]
                        same += 1
                    else:
                        assert index[a][t] != index[b][t]  # a collision in 2^30 slots is not expected here
                        differ += 1
        assert same > 0 and differ > 0

    def test_asymmetric_offsets(self):
        # scale 1, N_t = 4: dimension j of tiling t is displaced by t·(2j+1)/4 of a tile, so its
        # boundaries sit at k − t(2j+1)/4 (mod 1): dimension 0 of tiling 1 at 0.75, dimension 1 of
        # tiling 1 at 0.25 (−3/4 mod 1) and of tiling 3 at 0.75 (−9/4 mod 1).
        def changed(p, q):
            a, b = hashed(p, [1, 1], 4, 2**30), hashed(q, [1, 1], 4, 2**30)
            return [t for t in range(4) if a[t] != b[t]]

        assert changed([0.74, 0.1], [0.76, 0.1]) == [1]
        assert changed([0.1, 0.24], [0.1, 0.26]) == [1]
        assert changed([0.1, 0.74], [0.1, 0.76]) == [3]
        assert changed([0.24, 0.1], [0.26, 0.1]) == [3]  # dimension 0, tiling 3: −3/4 mod 1
        assert changed([0.49, 0.1], [0.51, 0.1]) == [2]
        assert changed([0.1, 0.49], [0.1, 0.51]) == [2]  # tiling 2 moves by 2/4 and 6/4 ≡ 2/4

    def test_spread_like_a_random_function(self):
        # 20000 distinct tiles into 2^16 slots: a uniform random function fills m(1 − e^{−n/m}) of them.
        n, m = 20000, 2**16
        out = np.zeros(1, dtype=np.int64)
        slots = set()
        for x in range(n):
            hashed_tiles(np.array([float(x)]), np.ones(1), 1, m, out)
            slots.add(int(out[0]))
        expected = m * (1 - math.exp(-n / m))
        assert abs(len(slots) - expected) < 0.02 * expected

    def test_fibonacci_hash_range(self):
        for key in (0, 1, 2**63, 2**64 - 1, 0x9E3779B97F4A7C15):
            for m in (1, 3, 2**31 - 1):
                assert 0 <= enc.fibonacci_hash(np.uint64(key), m) < m

    def test_non_finite_gives_nothing(self):
        out = out_buffer()
        assert hashed_tiles(np.array([math.inf, 0.0]), np.ones(2), 4, 64, out) == 0
        assert hashed_tiles(np.array([math.nan, 0.0]), np.ones(2), 4, 64, out) == 0

    def test_feature_map(self):
        fm = FeatureMap.hashed_tiles([4.0, 8.0], 8, 4096)
        assert (fm.n_features, fm.n_active, fm.dim) == (4096, 8, 2)
        assert fm.encode([0.1, -0.2]).tolist() == hashed([0.1, -0.2], [4.0, 8.0], 8, 4096)


# -- Albus's CMAC with the Fibonacci hash (§2.2.3, §5.5.1) ---------------------------------------------
W = 2**64
# (√5 − 1)/2 · 2^64 = 11400714819323198485.9516…, so §5.5.1's F (the nearest integer) is …486.
F = 11400714819323198486


def hash_by_hand(K: int, m: int) -> int:
    """H(K) = fix(m·((F/w)·K mod 1)) in exact integer arithmetic: floor(m·(F·K mod w) / w)."""
    return m * (F * K % W) // W


def cmac_indices(obs, low, high, n_partitions, n_tilings, m):
    out = out_buffer()
    count = cmac(np.array(obs, dtype=np.float64), np.array(low, dtype=np.float64), np.array(high, dtype=np.float64),
                 n_tilings, n_partitions, m, out)
    return out[:count].tolist()


class TestCmac:
    def test_the_multiplier_is_the_nearest_integer_to_the_golden_fraction_of_w(self):
        from decimal import Decimal, getcontext

        getcontext().prec = 50
        exact = (Decimal(5).sqrt() - 1) / 2 * W
        assert F == int(exact.to_integral_value()) == int(enc.FIBONACCI_NEAREST) and abs(F - exact) < Decimal("0.5")
        assert int(enc.FIBONACCI) == F - 1  # Knuth's odd multiplier, which hashed_tiles keeps

    def test_hash_values_by_hand(self):
        # 0.6180339887…·K mod 1, times m, truncated: K = 1 → 0.618034·2048 = 1265.7 → 1265.
        assert [hash_by_hand(K, 2048) for K in (1, 2, 3)] == [1265, 483, 1749]
        for K, expected in ((1, 1265), (2, 483), (3, 1749), (31, 325), (2560, hash_by_hand(2560, 2048))):
            assert enc.multiplicative_hash(np.uint64(K), enc.FIBONACCI_NEAREST, 2048) == expected
        for m in (2048, 1000, 4099, 2**31 - 1):  # the kernel is the exact formula, powers of two or not
            for K in list(range(1, 3000)) + [2**40 + 7, 2**63 + 5, 2**64 - 1]:
                assert enc.multiplicative_hash(np.uint64(K), enc.FIBONACCI_NEAREST, m) == hash_by_hand(K, m)

    def test_indices_by_hand(self):
        # Box [0, 7]³, 7 sections (one unit each), m_n = 5 layers displaced by 1/5 of a section.
        # x = (0.1, 3.5, 6.9): layer k's cell is floor(x_j + k/5) per variable:
        #   x₀: 0 0 0 0 0;  x₁: 3 3 3 4 4 (3.5 + 0.6 = 4.1);  x₂: 6 7 7 7 7.
        # 0-based flat index k·8³ + c₀·8² + c₁·8 + c₂ = 30, 543, 1055, 1575, 2087; K is one more.
        keys = [31, 544, 1056, 1576, 2088]
        expected = [hash_by_hand(K, 2048) for K in keys]
        assert expected == [325, 431, 1318, 44, 931]
        assert cmac_indices([0.1, 3.5, 6.9], [0, 0, 0], [7, 7, 7], 7, 5, 2048) == expected
        # The conceptual cells are the tile coder's: the same observation through tile_code, plus one.
        out = out_buffer()
        tile_code(np.array([0.1, 3.5, 6.9]), np.zeros(3), np.full(3, 7.0), 5, 7, out)
        assert (out[:5] + 1).tolist() == keys
        # One dimension, box [-1, 1], 7 sections of 2/7: x = 0 is 3.5 sections in → cells 3 3 3 4 4.
        assert cmac_indices([0.0], [-1], [1], 7, 5, 64) == [hash_by_hand(k * 8 + c + 1, 64)
                                                           for k, c in enumerate((3, 3, 3, 4, 4))]

    def test_indices_in_range_clipped_and_nan(self):
        rng = np.random.default_rng(3)
        fm = FeatureMap.cmac([-1, -2, -3], [1, 2, 3], 7, 5, 1000)
        for obs in rng.normal(0, 3, size=(500, 3)):
            f = fm.encode(obs)
            assert f.size == 5 and f.min() >= 0 and f.max() < 1000
        assert fm.encode([50.0, 0, 0]).tolist() == fm.encode([1.0, 0, 0]).tolist()  # clipped to the box
        assert fm.encode([-50.0, 0, 0]).tolist() == fm.encode([-1.0, 0, 0]).tolist()
        assert cmac_indices([math.nan, 0.0, 0.0], [-1, -2, -3], [1, 2, 3], 7, 5, 1000) == []

    def test_feature_map(self):
        fm = FeatureMap.cmac([0, 0, 0], [7, 7, 7], 7, 5, 2048)
        assert (fm.n_features, fm.n_active, fm.dim, fm.conceptual_size) == (2048, 5, 3, 5 * 8**3)
        assert fm.label == "cmac(m_n=5, sections=7, m=2048)"
        assert fm.param_arrays()[0].tolist() == [3, 7, 5, 2048, 0]
        assert fm.encode([0.1, 3.5, 6.9]).tolist() == [325, 431, 1318, 44, 931]
        # Nearby inputs share most of their m_n cells (generalisation); far ones share none.
        near, far = set(fm.encode([3.0, 3.0, 3.0])), set(fm.encode([3.5, 3.0, 3.0]))
        assert len(near & far) == 3 and not near & set(fm.encode([6.0, 0.5, 1.0]))

    def test_collision_rate_for_the_pitch_memory(self):
        # The pitch task's CMAC: M = 5·8³ = 2,560 conceptual cells.
        rates = {m: cmac_collisions(FeatureMap.cmac([-1] * 3, [1] * 3, 7, 5, m)) for m in (1024, 2048, 4096)}
        two_k = rates[2048]
        assert (two_k.conceptual, two_k.physical, two_k.used) == (2560, 2048, 2037)
        # At least 2·(M − m) = 1,024 cells must share when 2,560 go into 2,048: the hash gets 1,046.
        assert two_k.collision_rate == 1046 / 2560 and two_k.collision_rate >= 2 * (2560 - 2048) / 2560
        assert two_k.random_rate == pytest.approx(1 - (1 - 1 / 2048) ** 2559) and two_k.random_rate > 0.7
        assert rates[4096].collision_rate == 0.0 and rates[1024].collision_rate > 0.99
        # Fibonacci hashing spreads the consecutive addresses of one input's layers apart.
        assert two_k.input_rate == rates[4096].input_rate == 0.0
        with pytest.raises(ValueError, match="needs a cmac feature map"):
            cmac_collisions(FeatureMap.tiles([0], [1], 4, 4))


# -- the dispatcher -----------------------------------------------------------------------------
MAPS = [
    FeatureMap.tabular(25),
    FeatureMap.boxes(),
    FeatureMap.grid([-1.2, -0.07], [0.6, 0.07], 9),
    FeatureMap.tiles([-1.2, -0.07], [0.6, 0.07], 9, 10),
    FeatureMap.tiles([0.0, -1.0, 2.0], [1.0, 1.0, 3.0], 4, 5),
    FeatureMap.hashed_tiles([8 / 1.8, 8 / 0.14], 8, 4096),
    FeatureMap.hashed_tiles([7 / 30, 7 / 1, 7 / 30], 5, 1000),
    FeatureMap.cmac([-0.26, -0.0087, -0.26], [0.26, 0.0087, 0.26], 7, 5, 2048),
    FeatureMap.sections([[-1.0, -0.2, 0.0, 0.5, 1.0], [0.0, 3.0], [-2.0, -1.0, 0.0, 1.0]]),
]


def random_observation(fm: FeatureMap, rng) -> np.ndarray:
    if fm.kind == "tabular":
        return np.array([float(rng.integers(fm.n_states))])
    if fm.kind == "boxes":
        return rng.uniform([-2.6, -1.5, -0.25, -2.0], [2.6, 1.5, 0.25, 2.0])
    if fm.kind == "hashed_tiles":
        return rng.normal(0, 5, size=fm.dim)
    if fm.kind == "sections":
        return rng.uniform(-2.5, 3.5, size=fm.dim)
    low, high = np.array(fm.low), np.array(fm.high)
    return rng.uniform(low - 0.2 * (high - low), high + 0.2 * (high - low))


class TestDispatcher:
    def test_kind_codes(self):
        assert KIND_CODES == {"tabular": TABULAR, "boxes": BOXES, "grid": GRID, "tiles": TILES,
                              "hashed_tiles": HASHED_TILES, "cmac": CMAC, "sections": SECTIONS,
                              "prototypes": enc.PROTOTYPES}
        assert [fm.kind_code for fm in MAPS] == [0, 1, 2, 3, 3, 4, 4, 5, 6]

    def test_param_arrays(self):
        ints, floats = FeatureMap.tiles([-1.2, -0.07], [0.6, 0.07], 9, 10).param_arrays()
        assert ints.dtype == np.int64 and ints.tolist() == [2, 9, 10, 0, 0]
        assert floats.tolist() == [-1.2, -0.07, 0.6, 0.07]
        ints, floats = FeatureMap.hashed_tiles([2.0, 3.0], 8, 4096).param_arrays()
        assert ints.tolist() == [2, 0, 8, 4096, 0] and floats.tolist() == [2.0, 3.0]
        assert FeatureMap.tabular(25).param_arrays()[0].tolist() == [1, 0, 1, 25, 0]
        assert FeatureMap.boxes().param_arrays()[0].tolist() == [4, 0, 1, 0, 0]

    @pytest.mark.parametrize("fm", MAPS, ids=[fm.label for fm in MAPS])
    def test_equals_direct_encoder(self, fm):
        rng = np.random.default_rng(6)
        ints, floats = fm.param_arrays()
        out = out_buffer()
        for _ in range(200):
            obs = random_observation(fm, rng)
            count = encode(fm.kind_code, ints, floats, obs, out)
            direct = fm.encode(obs).tolist() if fm.kind != "boxes" or box(*obs) is not None else []
            assert out[:count].tolist() == direct

    def test_one_compiled_row_per_learner(self):
        compiled = compile_feature_maps(MAPS)
        m = len(MAPS)
        assert compiled.int_params.shape == (m, enc.N_INT_PARAMS)
        # the sections' 3 counts and 5 + 2 + 4 boundaries, the others zero-padded
        assert compiled.float_params.shape == (m, 14)
        assert compiled.n_features.tolist() == [fm.n_features for fm in MAPS] and MAPS[-1].n_features == 4 * 1 * 3
        assert compiled.n_active.tolist() == [1, 1, 1, 10, 5, 8, 5, 5, 1]
        features = np.zeros((m, compiled.n_active.max()), dtype=np.int64)
        rng = np.random.default_rng(7)
        for _ in range(50):
            for i, fm in enumerate(MAPS):
                obs = random_observation(fm, rng)
                count = encode(compiled.kinds[i], compiled.int_params[i], compiled.float_params[i], obs, features[i])
                expected = fm.encode(obs).tolist() if fm.kind != "boxes" or box(*obs) is not None else []
                assert features[i, :count].tolist() == expected

    def test_guards(self):
        fm = FeatureMap.tiles([0.0], [1.0], 4, 8)
        ints, floats = fm.param_arrays()
        short = np.zeros(7, dtype=np.int64)
        assert encode(fm.kind_code, ints, floats, np.array([0.5]), short) == -1  # needs 8 slots
        assert encode(99, ints, floats, np.array([0.5]), np.zeros(8, dtype=np.int64)) == -1
        assert boxes_162(0.0, 0.0, 0.0, 0.0, np.zeros(0, dtype=np.int64)) == -1


# -- FeatureMap: validation and plain data ------------------------------------------------------
class TestValidation:
    @pytest.mark.parametrize(
        "kwargs, message",
        [
            (dict(kind="tiles", low=[0], high=[1], n_partitions=4, n_tilings=0), "n_tilings must be ≥ 1"),
            (dict(kind="tiles", low=[0], high=[1], n_partitions=0, n_tilings=4), "n_partitions must be ≥ 1"),
            (dict(kind="tiles", low=[0], high=[1], n_partitions=2.5, n_tilings=4), "n_partitions must be a positive integer"),
            (dict(kind="tiles", low=[0], high=[1], n_partitions=True, n_tilings=4), "positive integer"),
            (dict(kind="tiles", low=[0, 1], high=[1, 1], n_partitions=4, n_tilings=4), "dimension 1 has low=1.0 ≥ high=1.0"),
            (dict(kind="grid", low=[2], high=[1], n_partitions=4), "low < high"),
            (dict(kind="grid", low=[0, 0], high=[1], n_partitions=4), "low has 2 components but high has 1"),
            (dict(kind="grid", low=[0, -math.inf], high=[1, 1], n_partitions=4), "low must be finite"),
            (dict(kind="grid", low=[0], high=[1], n_partitions=4, n_tilings=3), "use kind='tiles'"),
            (dict(kind="grid", low=[0], high=[1]), "needs n_partitions"),
            (dict(kind="tiles", low=[0], high=[1], n_partitions=4), "needs n_tilings"),
            (dict(kind="boxes", n_tilings=2), "does not take n_tilings"),
            (dict(kind="tabular", n_states=0), "n_states must be ≥ 1"),
            (dict(kind="hashed_tiles", scale=[1.0], n_tilings=8, table_size=2**32), "table_size must be ≤"),
            (dict(kind="hashed_tiles", scale=[0.0], n_tilings=8, table_size=64), "scale .* must be > 0"),
            (dict(kind="hashed_tiles", scale=[1.0], n_tilings=8), "needs table_size"),
            (dict(kind="grid", low=[0] * 4, high=[1] * 4, n_partitions=1000), "more than the 2147483647"),
            (dict(kind="voronoi"), "unknown feature map kind 'voronoi'"),
        ],
    )
    def test_errors(self, kwargs, message):
        with pytest.raises(ValueError, match=message):
            FeatureMap(**kwargs)

    def test_observation_shape_mismatch(self):
        fm = FeatureMap.tiles([0, 0], [1, 1], 4, 4)
        with pytest.raises(ValueError, match="observation has 3 components, this tiles map expects 2"):
            fm.encode([0.1, 0.2, 0.3])
        with pytest.raises(ValueError, match="expects 4"):
            FeatureMap.boxes().encode([0.0, 0.0])

    def test_aliases_and_normal_form(self):
        fm = FeatureMap("Tile-Coding", low=np.array([0, 0]), high=(1, 2.0), n_partitions=np.int64(4), n_tilings=4.0)
        assert fm.kind == "tiles" and fm.low == (0.0, 0.0) and fm.high == (1.0, 2.0)
        assert fm.n_partitions == 4 and isinstance(fm.n_partitions, int) and fm.n_tilings == 4
        assert FeatureMap("hashed", scale=[1.0], n_tilings=5, table_size=64).kind == "hashed_tiles"
        assert FeatureMap("Albus-CMAC", low=[0], high=[1], n_partitions=7, n_tilings=5, table_size=64).kind == "cmac"
        assert hash(fm) == hash(FeatureMap.tiles([0, 0], [1, 2], 4, 4))

    @pytest.mark.parametrize("fm", MAPS, ids=[fm.label for fm in MAPS])
    def test_round_trip(self, fm):
        data = json.loads(json.dumps(fm.to_dict()))
        assert FeatureMap.from_dict(data) == fm

    def test_from_dict_errors(self):
        with pytest.raises(ValueError, match="unknown feature map setting\\(s\\): n_tiles"):
            FeatureMap.from_dict({"kind": "tiles", "n_tiles": 3})
        with pytest.raises(ValueError, match="needs a 'kind'"):
            FeatureMap.from_dict({"n_tilings": 3})


# -- Gymnasium spaces ---------------------------------------------------------------------------
class TestGymnasiumSpaces:
    def test_mountain_car(self):
        env = gym.make("MountainCar-v0")
        space = env.observation_space
        fm = feature_map_for_box(space, "tiles", n_partitions=9, n_tilings=10)
        assert fm.low == (-1.2, -0.07) and fm.high == (0.6, 0.07)  # the declared bounds, not float32 noise
        assert (fm.n_features, fm.n_active) == (1000, 10)
        obs, _ = env.reset(seed=0)
        active = fm.encode(obs)
        assert active.size == 10 and active.max() < 1000
        grid = feature_map_for_box(space, "grid", n_partitions=9)
        assert grid.n_features == 81 and grid.encode(obs).size == 1
        cmac = feature_map_for_box(space, "hashed_tiles", n_partitions=8, n_tilings=8, table_size=4096)
        assert cmac.scale == pytest.approx((8 / 1.8, 8 / 0.14))
        assert cmac.encode(obs).size == 8
        with pytest.raises(ValueError, match="Barto's boxes read the cart-pole state"):
            feature_map_for_box(space, "boxes")

    def test_cart_pole_needs_explicit_bounds(self):
        space = gym.make("CartPole-v1").observation_space
        unbounded = r"unbounded in dimension\(s\) 1 \[-inf, inf\], 3 \[-inf, inf\].*low=\[...\] and high=\[...\]"
        with pytest.raises(ValueError, match=unbounded):
            feature_map_for_box(space, "tiles", n_partitions=6, n_tilings=8)
        with pytest.raises(ValueError, match="unbounded"):
            feature_map_for_box(space, "hashed_tiles", n_partitions=6, n_tilings=8, table_size=4096)
        fm = feature_map_for_box(space, "tiles", n_partitions=6, n_tilings=8,
                                 low=[-2.4, -3.0, -0.21, -3.5], high=[2.4, 3.0, 0.21, 3.5])
        assert fm.n_features == 8 * 7**4
        assert feature_map_for_box(space, "hashed_tiles", scale=[1, 1, 10, 1], n_tilings=4, table_size=512).dim == 4
        boxes = feature_map_for_box(space, "boxes")
        obs, _ = gym.make("CartPole-v1").reset(seed=1)
        assert boxes.encode(obs).size == 1 and fm.encode(obs).size == 8
        with pytest.raises(ValueError, match="low has 2 components but the observation space has 4"):
            feature_map_for_box(space, "grid", n_partitions=3, low=[0, 0], high=[1, 1])

    def test_other_spaces(self):
        assert feature_map_for_box(gym.spaces.Discrete(16), "tabular").n_features == 16
        with pytest.raises(ValueError, match="use kind='tabular'"):
            feature_map_for_box(gym.spaces.Discrete(16), "grid", n_partitions=3)
        with pytest.raises(ValueError, match="1-D Box"):
            feature_map_for_box(gym.spaces.Box(0, 1, shape=(2, 2)), "grid", n_partitions=3)
        with pytest.raises(ValueError, match="unknown feature map setting"):
            feature_map_for_box(gym.spaces.Box(0, 1, shape=(2,)), "grid", n_partitions=3, n_tiles=2)


def test_drives_the_step_at_a_time_agent():
    from amrls import AMRLSAgent, EnsembleSpec, LearnerSpec

    env = gym.make("MountainCar-v0")
    fm = feature_map_for_box(env.observation_space, "tiles", n_partitions=9, n_tilings=10)
    spec = EnsembleSpec(learners=(LearnerSpec("sarsa_lambda", alpha=0.1 / 10, lam=0.8),))
    agent = AMRLSAgent(spec, n_features=fm.n_features, n_actions=3, featurize=fm.encode, n_active=fm.n_active)
    obs, _ = env.reset(seed=0)
    action = agent.begin_episode(obs)
    for _ in range(50):
        obs, reward, terminated, truncated, _ = env.step(action)
        action = agent.step(reward, obs, terminated, truncated)
        if action is None:
            break
    assert np.count_nonzero(agent.state.W) > 0


def test_hashed_tiles_equals_its_per_tile_reference():
    # hashed_tiles computes every tiling's key at once; hash_tile is the one-tile definition.
    rng = np.random.default_rng(8)
    out = np.zeros(16, dtype=np.int64)
    for n_tilings, d in ((1, 1), (2, 4), (3, 3), (8, 2), (16, 5)):
        scale = rng.uniform(0.1, 10, size=d)
        for obs in rng.normal(0, 20, size=(100, d)):
            assert hashed_tiles(obs, scale, n_tilings, 1000, out) == n_tilings
            keys = [np.uint64(enc.hash_tile(t, obs, scale, n_tilings)) for t in range(n_tilings)]
            expected = [enc.fibonacci_hash(key, 1000) for key in keys]
            assert out[:n_tilings].tolist() == expected


# -- prototypes: the nearest of given states (§4.3's table whose states are the exemplars') -------
class TestPrototypes:
    STATES = [[0.0, 0.0], [1.0, 1.0], [0.0, 0.0], [3.0, -1.0]]
    SCALE = [1.0, 2.0]

    def test_hand_computed_cells_and_ties(self):
        fm = FeatureMap.prototypes(self.STATES, self.SCALE)
        assert (fm.kind, fm.kind_code, fm.n_features, fm.n_active, fm.dim) == ("prototypes", enc.PROTOTYPES, 4, 1, 2)
        assert fm.label == "prototypes(4)"
        # scaled squared distances to the four: (0.1, 0.2) → 0.17, 5.45, 0.17, 12.37: the first of the two
        assert fm.encode([0.1, 0.2]).tolist() == [0]  # the duplicate (index 2) is never nearest
        # (0.5, 0.5): 0.25 + 1 to both 0 and 1, a tie: the first
        assert fm.encode([0.5, 0.5]).tolist() == [0]
        assert fm.encode([0.5, 0.51]).tolist() == [1]
        # the scale weighs v twice: (2, 0) is 4 from (0, 0), 1 + 4 = 5 from (1, 1), 1 + 4 = 5 from (3, −1)
        assert fm.encode([2.0, 0.0]).tolist() == [0]
        assert fm.encode([2.2, -0.3]).tolist() == [3]
        ints, floats = fm.param_arrays()
        assert ints.tolist() == [2, 0, 1, 4, 0] and floats.tolist() == [1.0, 2.0, 0, 0, 1, 1, 0, 0, 3, -1]
        out = out_buffer()
        assert encode(fm.kind_code, ints, floats, np.array([np.nan, 0.0]), out) == 0  # NaN: no feature
        assert encode(fm.kind_code, ints, floats, np.array([0.1, 0.2]), np.zeros(0, dtype=np.int64)) == -1

    def test_compiled_equals_a_brute_force_search(self):
        rng = np.random.default_rng(11)
        states, scale = rng.uniform(-1, 1, (300, 5)), np.array([1.0, 0.5, 2.0, 10.0, 0.01])
        fm = FeatureMap.prototypes(states, scale)
        ints, floats = fm.param_arrays()
        out = out_buffer()
        for obs in rng.uniform(-1.2, 1.2, (200, 5)):
            expected = int(np.argmin((((states - obs) * scale) ** 2).sum(axis=1)))
            assert encode(fm.kind_code, ints, floats, obs, out) == 1 and out[0] == expected
            assert fm.encode(obs).tolist() == [expected]
        compiled = compile_feature_maps([fm, FeatureMap.grid([-1.0] * 5, [1.0] * 5, 3)])  # beside a shorter row
        assert compiled.n_features.tolist() == [300, 243] and compiled.float_params.shape == (2, 5 + 300 * 5)

    def test_plain_data_round_trip(self):
        fm = FeatureMap.prototypes(np.array(self.STATES) + 0.1, self.SCALE)
        data = json.loads(json.dumps(fm.to_dict()))
        assert data["kind"] == "prototypes" and len(data["states"]) == 4
        back = FeatureMap.from_dict(data)
        assert back == fm and back.param_arrays()[1].tolist() == fm.param_arrays()[1].tolist()

    def test_saved_with_an_agent(self, tmp_path):
        from amrls.ensemble import AMRLSAgent, EnsembleSpec
        from amrls.learners import LearnerSpec

        fm = FeatureMap.prototypes(self.STATES, self.SCALE)
        agent = AMRLSAgent(EnsembleSpec((LearnerSpec("sarsa_lambda"),)), fm.n_features, 3, feature_map=fm)
        agent.state.W[0, 0, 1, 3] = 2.5
        loaded = AMRLSAgent.load(agent.save(tmp_path / "proto"))
        assert loaded.feature_map == fm and loaded.state.W[0, 0, 1, 3] == 2.5
        assert loaded.greedy_action(np.array([2.9, -1.0])) == 1

    @pytest.mark.parametrize("states, scale, message", [
        ([], [1.0], r"non-empty \(N, 1\) array .* got shape \(0,\)"),
        ([[0.0, np.nan]], [1.0, 1.0], r"must be finite; state 0 is \[0.0, nan\]"),
        ([[1.0, 2.0, 3.0]], [1.0, 1.0], r"\(N, 2\) array .* got shape \(1, 3\)"),
        ([[1.0, 2.0], [3.0]], [1.0, 1.0], "rows of 2 numbers"),
        ([1.0, 2.0], [1.0, 1.0], r"got shape \(2,\)"),
        ([[1.0, 2.0]], [0.0, 1.0], "distance scaling must be > 0"),
        ([[1.0, 2.0]], [np.inf, 1.0], "scale must be finite"),
    ])
    def test_bad_input_is_one_line(self, states, scale, message):
        with pytest.raises(ValueError, match=message) as info:
            FeatureMap.prototypes(states, scale)
        assert "\n" not in str(info.value)

    def test_needs_its_settings(self):
        with pytest.raises(ValueError, match="a prototypes feature map needs scale"):
            FeatureMap("prototypes", states=[[0.0]])
        with pytest.raises(ValueError, match="does not take low"):
            FeatureMap("prototypes", states=[[0.0]], scale=[1.0], low=[0.0])
        with pytest.raises(ValueError, match="has 2 components, this prototypes map expects 1"):
            FeatureMap.prototypes([[0.0]], [1.0]).encode([0.0, 1.0])


def test_a_map_the_learners_share_is_encoded_once_and_copied():
    """compile_feature_maps names each learner's first identical map; encode_learners copies its features, which
    are the ones encoding the map again would give (equal maps built separately count as the same)."""
    from amrls.features.encoders import encode, encode_learners
    from amrls.features.maps import FeatureMap, compile_feature_maps

    tiles = FeatureMap.tiles((-1.2, -0.07), (0.5, 0.07), 9, 10)
    again = FeatureMap.tiles((-1.2, -0.07), (0.5, 0.07), 9, 10)
    other = FeatureMap.tiles((-1.2, -0.07), (0.5, 0.07), 8, 10)
    compiled = compile_feature_maps((tiles, other, again, other))
    assert compiled.first_copy.tolist() == [0, 1, 0, 1]
    active = np.full((4, 10), -1, dtype=np.int64)
    counts = np.zeros(4, dtype=np.int64)
    for obs in np.random.default_rng(0).uniform((-1.2, -0.07), (0.5, 0.07), (20, 2)):
        assert encode_learners(compiled, obs, active, counts) == 1
        for i in range(4):
            alone = np.zeros(10, dtype=np.int64)
            n = encode(compiled.kinds[i], compiled.int_params[i], compiled.float_params[i], obs, alone)
            assert counts[i] == n == 10 and np.array_equal(active[i], alone)
