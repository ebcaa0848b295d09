"""Compiled feature encoders: an observation → a short list of active binary features.

Every learner is linear over sparse binary features: ``Q(s, a) = Σ_{f ∈
active(s)} W[a, f]``, Eq. (2.9) with binary ``f_s(i)`` (§2.2.2). An encoder writes the indices of ``active(s)`` into the
caller's int64 array ``out`` and returns how many it wrote. Encoders never
allocate (every buffer comes from the caller, ``amrls.utils.jit.kernel``).

Return values shared by every encoder
-------------------------------------
``k > 0``
    ``out[:k]`` holds the active feature indices, each in ``0 .. n_features-1``.
``0``
    No feature is active: the cart-pole state is outside Barto's boxes (a
    failure, see :func:`boxes_162`), a tabular index is out of range, or the
    observation holds a NaN. Every Q-value is then 0, which is what a
    terminal state's bootstrap should be.
``-1``
    ``out`` is too short (it needs ``n_active`` slots) or the kind code is
    unknown; nothing was written. The Python layer (``FeatureMap``) sizes
    ``out`` itself, so this only guards a compiled caller's mistake against
    writing out of bounds.

The encoders
------------
* :func:`tabular` — one-hot: the observation *is* the state index.
* :func:`boxes_162` — Barto, Sutton & Anderson's (1983) 162 boxes for the cart-pole.
* :func:`uniform_grid` — the cell of a uniform ``N_p``-per-dimension grid.
* :func:`tile_code` — §3.4.9 tile coding: ``N_t`` uniformly offset grid tilings.
* :func:`hashed_tiles` — tiles3-style tilings with asymmetric offsets, hashed into
  a table of fixed size.
* :func:`cmac` — Albus's CMAC of §2.2.3 / §5.5.1: ``m_n`` layers of cells over
  uniform sections (the cells of :func:`tile_code`), the conceptual address
  mapped into a physical memory of size m by the Fibonacci hash.
* :func:`sections` — the cell of a product of per-variable sections with given
  boundaries (Table 5.16's divisions of the altitude task, §5.5.2).
* :func:`prototypes` — the cell of the nearest of given prototype states (a
  nearest-prototype partition: §4.3's table whose states are the exemplars').
* :func:`encode` — one dispatcher over all kinds driven by integer codes and
  parameter arrays, so a compiled loop can give each learner its own map.
"""

from __future__ import annotations

import math

import numpy as np

from amrls.utils.jit import kernel

# Kind codes of the dispatcher :func:`encode` (``FeatureMap.kind_code``); the kinds' names,
# parameters and aliases are in ``amrls.features.maps.FEATURE_KINDS``.
TABULAR = 0
BOXES = 1
GRID = 2
TILES = 3
HASHED_TILES = 4
CMAC = 5
SECTIONS = 6
PROTOTYPES = 7

# Columns of a map's integer parameter row (``FeatureMap.param_arrays``).
I_DIM = 0  # number of observation components the map reads
I_N_PARTITIONS = 1  # N_p (grid, tiles)
I_N_TILINGS = 2  # N_t (tiles, hashed_tiles); 1 for the one-feature maps
I_SIZE = 3  # n_states (tabular), table_size (hashed_tiles, cmac) or the prototypes' number
I_OFFSETS = 4  # tiles: 0 uniform offsets (§3.4.9), 1 tiles3's asymmetric offsets
N_INT_PARAMS = 5

# Barto, Sutton & Anderson's (1983) box boundaries, as in Sutton & Anderson's pole.c, in
# the units of the state: metres, m/s, radians, rad/s. pole.c writes the angles as truncated
# literals (one_degree = 0.0174532, ...); these are the radians to double
# precision (< 1e-6 rad away from pole.c's): the inner boundaries as
# math.radians / numpy.radians compute them, and the failure limit exactly as
# Gymnasium's CartPole does (12·2π/360, one ulp below math.radians(12)), so that
# "no active feature" coincides with Gymnasium's termination (|θ| > 12°, |x| > 2.4).
X_LIMIT = 2.4
X_INNER = 0.8
X_DOT_INNER = 0.5
ONE_DEGREE = math.radians(1.0)
SIX_DEGREES = math.radians(6.0)
TWELVE_DEGREES = 12 * 2 * math.pi / 360
FIFTY_DEGREES = math.radians(50.0)
N_BOXES = 162

# Hash constants (see :func:`hash_tile`).
_SEED = np.uint64(0x243F6A8885A308D3)  # the first hex digits of π: any fixed nonzero word
_GAMMA = np.uint64(0x9E3779B97F4A7C15)  # splitmix64's increment
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
# Multipliers F of the multiplicative hash of §5.5.1 for the word size w = 2^64. w·(√5 − 1)/2 =
# 11400714819323198485.95…: §5.5.1's F, "the nearest integer", is …486 (FIBONACCI_NEAREST, the cmac's);
# Knuth's, the nearest odd integer (prime to w), is …485 (FIBONACCI, hashed_tiles', kept so their indices stay).
FIBONACCI = np.uint64(0x9E3779B97F4A7C15)
FIBONACCI_NEAREST = np.uint64(0x9E3779B97F4A7C16)
_LOW32 = np.uint64(0xFFFFFFFF)
MAX_TABLE_SIZE = 2**31 - 1  # the multiplicative mapping below needs table_size < 2^32
_COORD_LIMIT = 2.0**53  # tile coordinates are clipped here so they fit in int64 exactly


@kernel
def tabular(state, n_states, out):
    """One-hot coding: the single active feature is the state index itself.

    ``state`` is a number (an integer valued float is accepted, as the
    dispatcher passes observations as float64). Returns 1, or 0 when ``state``
    is not an integer in ``0 .. n_states - 1``.
    """
    if out.shape[0] < 1:
        return -1
    if not (state >= 0 and state < n_states):  # also rejects NaN
        return 0
    index = int(state)
    if index != state:
        return 0
    out[0] = index
    return 1


@kernel
def boxes_162(x, x_dot, theta, theta_dot, out):
    """Barto, Sutton & Anderson's (1983) 162 boxes = 3 × 3 × 6 × 3, as ``get_box`` of pole.c.

    Boundaries (Barto et al. 1983): x at ±0.8 m (failure beyond ±2.4); ẋ at ±0.5 m/s;
    θ at 0, ±1°, ±6° (failure beyond ±12°); θ̇ at ±50°/s. θ and θ̇ are in radians.
    Each interval is closed below and open above, as pole.c's chain of ``<``::

        box = i_x + 3·i_ẋ + 9·i_θ + 54·i_θ̇
        i_x : x < −0.8 → 0,  x < 0.8 → 1,  else 2
        i_ẋ : ẋ < −0.5 → 0,  ẋ < 0.5 → 1,  else 2
        i_θ : θ < −6° → 0, θ < −1° → 1, θ < 0 → 2, θ < 1° → 3, θ < 6° → 4, else 5
        i_θ̇ : θ̇ < −50°/s → 0,  θ̇ < 50°/s → 1,  else 2

    so x = 0.8 is in the right box, θ = 0 in the first positive one. The single
    active feature is ``box`` (0..161). Where pole.c returns −1 to signal failure
    (x < −2.4, x > 2.4, θ < −12° or θ > 12°; the limits themselves are inside),
    this returns 0 active features; so it does for a NaN component. Infinite
    velocities are legitimate: they fall in the outer velocity boxes.
    """
    if out.shape[0] < 1:
        return -1
    if not (x >= -X_LIMIT and x <= X_LIMIT and theta >= -TWELVE_DEGREES and theta <= TWELVE_DEGREES):
        return 0
    if x_dot != x_dot or theta_dot != theta_dot:
        return 0

    if x < -X_INNER:
        box = 0
    elif x < X_INNER:
        box = 1
    else:
        box = 2

    if x_dot < -X_DOT_INNER:
        pass
    elif x_dot < X_DOT_INNER:
        box += 3
    else:
        box += 6

    if theta < -SIX_DEGREES:
        pass
    elif theta < -ONE_DEGREE:
        box += 9
    elif theta < 0.0:
        box += 18
    elif theta < ONE_DEGREE:
        box += 27
    elif theta < SIX_DEGREES:
        box += 36
    else:
        box += 45

    if theta_dot < -FIFTY_DEGREES:
        pass
    elif theta_dot < FIFTY_DEGREES:
        box += 54
    else:
        box += 108

    out[0] = box
    return 1


@kernel
def _grid_coordinate(value, low, high, n_partitions):
    """Position of ``value`` on [low, high] in tile widths, clipped to [0, n_partitions]; NaN stays NaN."""
    u = (value - low) / (high - low) * n_partitions
    if u < 0.0:
        return 0.0
    if u > n_partitions:
        return float(n_partitions)
    return u


@kernel
def uniform_grid(obs, low, high, n_partitions, out):
    """The cell of a uniform grid: ``n_partitions`` equal intervals per dimension over [low, high].

    Components outside the box are clipped to it (x = high is in the last cell).
    The single active feature is the row-major (C order, the last dimension
    varying fastest) flat index of the cell, as ``numpy.ravel_multi_index``:
    ``Σ_j c_j · N_p^(d−1−j)``; there are ``N_p^d`` features. Reads
    ``obs[:len(low)]``. Returns 1, or 0 when a component is NaN.
    """
    if out.shape[0] < 1:
        return -1
    flat = 0
    for j in range(low.shape[0]):
        u = _grid_coordinate(obs[j], low[j], high[j], n_partitions)
        if u != u:
            return 0
        c = int(u)
        if c > n_partitions - 1:
            c = n_partitions - 1
        flat = flat * n_partitions + c
    out[0] = flat
    return 1


@kernel
def tile_code(obs, low, high, n_tilings, n_partitions, out, asymmetric=0):
    """Tile coding of §3.4.9: ``n_tilings`` grid tilings with uniform offsets, one active tile each.

    Construction. Let the tile width of dimension j be ``w_j = (high_j − low_j) / N_p``
    and ``u_j = (obs_j − low_j) / w_j`` the position in tile widths, clipped to
    [0, N_p]. Tiling t (t = 0 .. N_t−1) is the grid of width ``w_j`` displaced by
    ``t/N_t`` of a tile towards ``low``: its tile coordinate is
    ``c_j = floor(u_j + t/N_t)``. Tiling 0 is the plain N_p-partition grid; a
    displaced tiling needs one more tile to still cover [low, high], so every
    tiling has ``N_p + 1`` tiles per dimension (c_j ∈ 0 .. N_p; in tiling 0 the
    last tile holds only the point u_j = N_p). Active feature of tiling t::

        t · (N_p + 1)^d + Σ_j c_j · (N_p + 1)^(d−1−j)      (row-major flat index)

    so there are ``n = N_t · (N_p + 1)^d`` features, where the dissertation's
    Eq. (3.13) counts ``N_t · N_p^d`` (it leaves the edge tiles uncounted).
    Reads ``obs[:len(low)]``; returns ``n_tilings``, or 0 when a component is NaN.

    ``asymmetric = 1``: Sutton's tiles3 offsets instead, tiling t displaced by
    ``(t·(2j + 1) mod N_t)/N_t`` of a tile in dimension j (Miller & Glanz's
    displacement vector (1, 3, 5, …)), so the tilings are not all shifted along the
    diagonal; the same features and sizes, another partition of the box.
    """
    if out.shape[0] < n_tilings:
        return -1
    d = low.shape[0]
    side = n_partitions + 1
    per_tiling = 1
    for j in range(d):
        if obs[j] != obs[j]:
            return 0
        per_tiling *= side
    # Tiling-outer: each tiling's flat index is accumulated in a register and stored once.
    for t in range(n_tilings):
        offset = t / n_tilings
        flat = 0
        for j in range(d):
            if asymmetric:
                offset = ((t * (2 * j + 1)) % n_tilings) / n_tilings
            c = int(_grid_coordinate(obs[j], low[j], high[j], n_partitions) + offset)
            if c > n_partitions:
                c = n_partitions
            flat = flat * side + c
        out[t] = t * per_tiling + flat
    return n_tilings


@kernel(wraparound=True)
def _mix64(z):
    """splitmix64's finaliser: a bijection on 64-bit words in which every input bit flips about half the output bits."""
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@kernel(wraparound=True)
def multiplicative_hash(key, multiplier, table_size):
    """The multiplicative mapping of §5.5.1, ``H(K) = fix(m · ((F/w)·K mod 1))``, into ``0 .. m−1``, exactly.

    w = 2^64, F = ``multiplier``, m = ``table_size`` (< 2^32). With
    ``x = F·K mod w`` (uint64 wraparound), ``H = floor(x·m / 2^64)``: the high
    word of the 96-bit product x·m, from x's two 32-bit halves
    (``(x_hi·m + (x_lo·m >> 32)) >> 32``; neither product nor the sum overflows).
    """
    x = key * multiplier
    m = np.uint64(table_size)
    return np.int64(((x >> np.uint64(32)) * m + (((x & _LOW32) * m) >> np.uint64(32))) >> np.uint64(32))


@kernel(wraparound=True)
def fibonacci_hash(key, table_size):
    """Knuth's Fibonacci hashing (:func:`multiplicative_hash` with F = :data:`FIBONACCI`), for hashed_tiles.

    (For a power-of-two m this is what the top 32 bits of the fraction gave
    before, bit for bit.)
    """
    return multiplicative_hash(key, FIBONACCI, table_size)


@kernel(wraparound=True)
def hash_tile(tiling, obs, scale, n_tilings):
    """The 64-bit key of the tile of tiling ``tiling`` that contains ``obs`` (tiles3's coordinates).

    As tiles3's ``tiles``: ``q_j = floor(obs_j · scale_j · N_t)`` and the tile
    coordinate of dimension j in tiling t is ``(q_j + t·(2j + 1)) // N_t``, i.e.
    tiling t is displaced by ``t·(1, 3, 5, …)/N_t`` of a tile width. The key folds
    the tiling number and the coordinates through ``_mix64`` (order-sensitive, so
    the same coordinates in another tiling or another dimension give another key).
    """
    key = _mix64(_SEED ^ np.uint64(tiling))
    for j in range(scale.shape[0]):
        coord = (_tile_quantum(obs[j], scale[j], n_tilings) + tiling * (2 * j + 1)) // n_tilings
        key = _mix64((key ^ np.uint64(coord)) + _GAMMA)
    return key


@kernel
def _tile_quantum(value, scale, n_tilings):
    """tiles3's ``floor(value · scale · N_t)``, clipped to ±2^53 so the int64 cast never overflows."""
    v = np.floor(value * scale * n_tilings)
    if v > _COORD_LIMIT:
        v = _COORD_LIMIT
    elif v < -_COORD_LIMIT:
        v = -_COORD_LIMIT
    return np.int64(v)


@kernel(wraparound=True)
def hashed_tiles(obs, scale, n_tilings, table_size, out):
    """Hashed tile coding in the style of Sutton's tiles3: a CMAC with hash coding (§2.2.3).

    ``scale[j]`` is tiles per unit of ``obs[j]`` (tiles3 is called with
    ``obs · scale``); tiling t is displaced by ``t·(1, 3, 5, …)/n_tilings`` of a
    tile width (asymmetric offsets, see :func:`hash_tile`); the tile's
    coordinates and t are hashed into ``0 .. table_size−1`` by
    :func:`fibonacci_hash`. One active feature per tiling: ``out[t]``.

    tiles3's Python ``IHT`` is a dictionary that hands out consecutive indices
    and counts collisions; numba cannot carry one through a kernel, so this is a
    *fixed* hash, like tiles3 called with an integer size instead of an IHT (or
    the C version's ``UNH``): no memory of what was seen, no collision count, and
    two tiles (even two tilings of one observation) may share an index. Reads
    ``obs[:len(scale)]``; returns ``n_tilings``, or 0 when a component of
    ``obs · scale`` is NaN or infinite.
    """
    if out.shape[0] < n_tilings:
        return -1
    for j in range(scale.shape[0]):
        if not math.isfinite(obs[j] * scale[j]):
            return 0
    # hash_tile for every tiling at once, dimension-outer, the keys accumulating in out
    # (a uint64 key kept bit for bit in an int64 slot). For dimension j, one division
    # q = N_t·coord + remainder; then tiling t's coordinate (q + t·(2j+1)) // N_t
    # follows by carrying the running remainder: no division per tiling, where a loop
    # over hash_tile divides once per tiling and dimension.
    for t in range(n_tilings):
        out[t] = np.int64(_mix64(_SEED ^ np.uint64(t)))
    for j in range(scale.shape[0]):
        q = _tile_quantum(obs[j], scale[j], n_tilings)
        coord = q // n_tilings  # floor division: right for negative q too
        remainder = q - coord * n_tilings
        step = 2 * j + 1
        for t in range(n_tilings):
            out[t] = np.int64(_mix64((np.uint64(out[t]) ^ np.uint64(coord)) + _GAMMA))
            remainder += step
            while remainder >= n_tilings:
                remainder -= n_tilings
                coord += 1
    for t in range(n_tilings):
        out[t] = fibonacci_hash(np.uint64(out[t]), table_size)
    return n_tilings


@kernel(wraparound=True)
def cmac(obs, low, high, n_tilings, n_partitions, table_size, out):
    """Albus's CMAC (§2.2.3) with the multiplicative hash of §5.5.1: ``m_n = n_tilings`` active cells, hashed.

    Conceptual memory. Each variable's range [low_j, high_j] is divided into
    ``n_partitions`` sections (§5.5.1: 7) and quantised into ``m_n`` quanta per
    section (``q_j = floor(u_j·m_n)``, ``u_j`` the position in sections). Layer
    k = 0 .. m_n−1 is the grid of sections displaced by k quanta (Albus's
    diagonal offsets), and the input activates one cell per layer,
    ``c_j = floor((q_j + k)/m_n)`` — its m_n neighbours in conceptual memory. As
    ``floor((floor(m_n·u) + k)/m_n) = floor(u + k/m_n)``, these are exactly the
    cells of :func:`tile_code` with ``N_t = m_n``, ``N_p = n_partitions``, so
    this computes them with it: layer k's cell has the 0-based flat index
    ``k·(N_p+1)^d + Σ_j c_j (N_p+1)^(d−1−j)``, and the conceptual address is that
    plus one, ``1 ≤ K ≤ M = m_n·(N_p+1)^d`` (§5.5.1 numbers K from 1).

    Physical memory. ``H(K) = fix(m·((F/w)·K mod 1))`` (§5.5.1) with
    ``m = table_size``, w = 2^64 and F the nearest integer to (√5−1)/2·w
    (:data:`FIBONACCI_NEAREST`, :func:`multiplicative_hash`). Two cells, even
    two layers of one input, may share a physical cell
    (``amrls.features.maps.cmac_collisions`` counts them). Returns
    ``n_tilings``, or 0 when a component is NaN.
    """
    count = tile_code(obs, low, high, n_tilings, n_partitions, out)
    for t in range(count):
        out[t] = multiplicative_hash(np.uint64(out[t] + 1), FIBONACCI_NEAREST, table_size)
    return count


@kernel
def sections(obs, d, edges, out):
    """The cell of a product of sections: variable j is cut at its own boundaries (§5.5.2, Table 5.16).

    ``edges`` holds, for each of the ``d`` variables in turn, its number of
    sections ``n_j`` and then its ``n_j + 1`` increasing boundaries
    ``e_0 < e_1 < … < e_n``: ``[n_0, e_0 … e_n0, n_1, …]`` (the layout of
    ``FeatureMap.param_arrays`` for kind ``sections``). Section c is
    ``[e_c, e_(c+1))``, closed below and open above, and the last one is closed,
    ``[e_(n−1), e_n]``, as Table 5.16 writes them; a value outside
    ``[e_0, e_n]`` is clipped into the first or last section. The single active
    feature is the row-major flat index ``Σ_j c_j · Π_(i>j) n_i`` (as
    ``numpy.ravel_multi_index``); there are ``Π_j n_j`` features. Returns 1, or
    0 when a component is NaN.
    """
    if out.shape[0] < 1:
        return -1
    flat = 0
    pos = 0
    for j in range(d):
        n = int(edges[pos])
        x = obs[j]
        if x != x:
            return 0
        c = 0
        while c < n - 1 and x >= edges[pos + 2 + c]:  # past the boundary e_(c+1): the next section
            c += 1
        flat = flat * n + c
        pos += n + 2
    out[0] = flat
    return 1


@kernel(inline="always")
def nearest_point(points, width, n, obs, scale):
    """Index of the point nearest to ``obs`` of ``n`` points stored ``width`` numbers apart in ``points`` (a
    point's first ``len(obs)`` numbers are its coordinates), by the squared Euclidean distance after multiplying
    by ``scale``; ties go to the lowest index.

    Each distance is summed over the variables in order as ``(p_j·scale_j − obs_j·scale_j)²``: the EBP's
    nearest-exemplar rule (§4.1.2; :func:`amrls.evolution.policies.nearest_exemplar` is this over a genome's
    rows, ``width = d + 1``), so a prototype map over an EBP's exemplars picks the policy's exemplar.
    A NaN ``obs`` (every distance NaN) gives 0.
    """
    d = obs.shape[0]
    best = 0
    best_dist = np.inf
    for i in range(n):
        base = i * width
        dist = 0.0
        for j in range(d):
            diff = points[base + j] * scale[j] - obs[j] * scale[j]
            dist += diff * diff
        if dist < best_dist:
            best_dist = dist
            best = i
    return best


@kernel
def prototypes(obs, d, n, params, out):
    """The cell of the nearest prototype: one feature per prototype state, ``obs``'s the index of its nearest.

    ``params`` is ``[scale_0 … scale_(d−1), p_0 … p_(n−1)]`` with each prototype ``p_i`` its ``d``
    coordinates (the layout of ``FeatureMap.param_arrays`` for kind ``prototypes``); the distance is
    :func:`nearest_point`'s (the EBP's scaled Euclidean one, ties to the first prototype). A linear search
    (no scratch buffer: encoders do not allocate), so it costs ``O(n·d)`` a step. Returns 1, or 0 when a
    component of ``obs`` is NaN.
    """
    if out.shape[0] < 1:
        return -1
    for j in range(d):
        if obs[j] != obs[j]:
            return 0
    out[0] = nearest_point(params[d:], d, n, obs[:d], params[:d])
    return 1


@kernel
def encode(kind, int_params, float_params, obs, out):
    """Encode ``obs`` with the map described by ``(kind, int_params, float_params)``; returns the count.

    The arrays come from ``FeatureMap.param_arrays()`` (or, one row per learner,
    ``compile_feature_maps``). ``int_params``: ``[d, N_p, N_t, size, offsets]`` (columns
    ``I_DIM, I_N_PARTITIONS, I_N_TILINGS, I_SIZE, I_OFFSETS``). ``float_params``: ``low[0..d)``
    then ``high[0..d)`` for grid, tiles and cmac, ``scale[0..d)`` for hashed tiles,
    each variable's section count and boundaries for sections (:func:`sections`), the scale then the
    prototypes for prototypes (:func:`prototypes`), unused for tabular and boxes; a longer (padded) row is fine. ``obs`` is a
    float64 array: the state index at ``obs[0]`` for tabular, ``(x, ẋ, θ, θ̇)``
    for boxes.
    """
    d = int_params[I_DIM]
    if kind == TABULAR:
        return tabular(obs[0], int_params[I_SIZE], out)
    if kind == BOXES:
        return boxes_162(obs[0], obs[1], obs[2], obs[3], out)
    if kind == GRID:
        return uniform_grid(obs, float_params[:d], float_params[d : 2 * d], int_params[I_N_PARTITIONS], out)
    if kind == TILES:
        return tile_code(
            obs, float_params[:d], float_params[d : 2 * d], int_params[I_N_TILINGS], int_params[I_N_PARTITIONS], out,
            int_params[I_OFFSETS],
        )
    if kind == HASHED_TILES:
        return hashed_tiles(obs, float_params[:d], int_params[I_N_TILINGS], int_params[I_SIZE], out)
    if kind == CMAC:
        return cmac(obs, float_params[:d], float_params[d : 2 * d], int_params[I_N_TILINGS],
                    int_params[I_N_PARTITIONS], int_params[I_SIZE], out)
    if kind == SECTIONS:
        return sections(obs, d, float_params, out)
    if kind == PROTOTYPES:
        return prototypes(obs, d, int_params[I_SIZE], float_params, out)
    return -1


@kernel
def encode_learners(features, obs, active, counts):
    """Every learner's active features of ``obs`` (its own map, a row of a ``CompiledFeatures``) into ``active``.

    A map that an earlier learner has too (``features.first_copy``) is not
    encoded again: its features are copied (an AMRLS's learners usually share
    one map, and encoding is much of a step's cost on tiles or prototypes).
    Returns 1, or 0 when ``obs`` is not an observation of every map (an
    encoder refused it, or a tabular map got no valid state index).
    """
    ok = 1
    for i in range(features.kinds.shape[0]):
        j = features.first_copy[i]
        if j < i:
            counts[i] = counts[j]
            for k in range(counts[j]):
                active[i, k] = active[j, k]
        else:
            counts[i] = encode(features.kinds[i], features.int_params[i], features.float_params[i], obs, active[i])
        if counts[i] < 0 or (counts[i] == 0 and features.kinds[i] == TABULAR):
            ok = 0
    return ok
