"""Feature maps as configuration: what turns an observation into active features, and its size.

A :class:`FeatureMap` is a frozen description (kind + parameters) that

* validates itself (one clear ``ValueError`` per mistake),
* knows its size ``n_features`` (columns of a learner's ``W``) and ``n_active``
  (the most features one observation activates: the width of a learner's
  ``features`` row),
* encodes one observation in Python (:meth:`FeatureMap.encode`, for tests and
  the step-at-a-time ``AMRLSAgent``: pass ``featurize=fmap.encode``),
* lowers itself to the integer code and parameter arrays of the compiled
  dispatcher :func:`amrls.features.encoders.encode` (:meth:`FeatureMap.param_arrays`;
  :func:`compile_feature_maps` stacks one row per learner for a compiled loop),
* round-trips through plain data (:meth:`to_dict` / :meth:`from_dict`).

:func:`feature_map_for_box` builds a map from a Gymnasium observation space.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

from amrls.features import encoders as enc


@dataclass(frozen=True)
class FeatureKind:
    """One kind of feature map: its encoder code, a one-line meaning, its parameters and other names.

    ``params`` are the :class:`FeatureMap` parameters the kind needs (it takes
    no others); ``from_space`` those of them :func:`feature_map_for_box` reads
    from a Gymnasium observation space when they are not given, ``space_note``
    how; ``aliases`` the other names it is known by.
    """

    code: int
    description: str
    params: tuple[str, ...]
    from_space: tuple[str, ...] = ()
    space_note: str = ""
    aliases: tuple[str, ...] = ()


TILE_OFFSETS = {"uniform": 0, "asymmetric": 1}  # FeatureMap.offsets (tiles): the kernel's I_OFFSETS codes

FEATURE_KINDS: dict[str, FeatureKind] = {
    "tabular": FeatureKind(enc.TABULAR, "one-hot: the observation is the state index", ("n_states",),
                           ("n_states",), "n_states from a Discrete space", ("one_hot",)),
    "boxes": FeatureKind(enc.BOXES, "Barto, Sutton & Anderson's 162 cart-pole boxes of (x, ẋ, θ, θ̇)", (),
                         aliases=("box", "boxes_162")),
    "grid": FeatureKind(enc.GRID, "the cell of a uniform grid, n_partitions intervals per dimension",
                        ("low", "high", "n_partitions"), ("low", "high"), "low, high from the space's bounds",
                        ("uniform_grid",)),
    "tiles": FeatureKind(enc.TILES, "tile coding: n_tilings offset grid tilings, §3.4.9",
                         ("low", "high", "n_partitions", "n_tilings"), ("low", "high"),
                         "low, high from the space's bounds", ("tile", "tile_coding")),
    "hashed_tiles": FeatureKind(enc.HASHED_TILES, "tiles3-style tilings hashed into table_size entries",
                                ("scale", "n_tilings", "table_size"), ("scale",),
                                "or n_partitions for scale = n_partitions/(high − low) over the space's bounds",
                                ("hashed",)),
    "cmac": FeatureKind(enc.CMAC, "Albus's CMAC: n_tilings (m_n) neighbours over n_partitions sections, Fibonacci-"
                        "hashed into table_size (m) cells, §2.2.3 / §5.5.1",
                        ("low", "high", "n_partitions", "n_tilings", "table_size"), ("low", "high"),
                        "low, high from the space's bounds", ("albus_cmac",)),
    "sections": FeatureKind(enc.SECTIONS, "the cell of a product of sections, each variable cut at its own "
                            "boundaries (Table 5.16 of §5.5.2)", ("edges",), aliases=("divisions",)),
    "prototypes": FeatureKind(enc.PROTOTYPES, "the cell of the nearest prototype state (scaled Euclidean distance, "
                              "ties to the first): a table whose states are given states, as §4.3's exemplars",
                              ("states", "scale"), aliases=("nearest_prototype", "exemplars")),
}
KINDS = tuple(FEATURE_KINDS)
KIND_CODES = {name: kind.code for name, kind in FEATURE_KINDS.items()}  # name -> encoder code
KIND_ALIASES = {alias: name for name, kind in FEATURE_KINDS.items() for alias in kind.aliases}
# The parameters that are lists of numbers, one per observation component.
VECTOR_PARAMS = ("low", "high", "scale")
# Learners keep traces and their position map as int32 (amrls.ensemble.allocate_state).
MAX_FEATURES = 2**31 - 1
CARTPOLE_DIM = 4


def resolve_kind(kind: str) -> str:
    """Canonical name of a feature map kind: a name in :data:`FEATURE_KINDS` or one of its aliases."""
    if not isinstance(kind, str):
        raise ValueError(f"feature map kind must be a name, got {kind!r}; choose one of {', '.join(KINDS)}")
    key = kind.strip().lower().replace("-", "_").replace(" ", "_")
    key = KIND_ALIASES.get(key, key)
    if key not in FEATURE_KINDS:
        raise ValueError(f"unknown feature map kind {kind!r}; choose one of {', '.join(KINDS)}")
    return key


def _positive_int(name: str, value, upper: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, numbers.Real) and float(value).is_integer() and not isinstance(value, bool):
            value = int(value)
        else:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    value = int(value)
    if value < 1:
        raise ValueError(f"{name} must be ≥ 1, got {value}")
    if upper is not None and value > upper:
        raise ValueError(f"{name} must be ≤ {upper}, got {value}")
    return value


def _vector(name: str, value) -> tuple[float, ...]:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a sequence of numbers, got {value!r}") from None
    if array.ndim == 0:
        array = array.reshape(1)
    if array.ndim != 1 or array.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence of numbers, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return tuple(float(v) for v in array)


@dataclass(frozen=True)
class FeatureMap:
    """How an observation becomes active binary features: ``Q(s, a) = Σ_{f ∈ active(s)} W[a, f]`` (Eq. 2.9).

    Attributes
    ----------
    kind:
        A name in :data:`FEATURE_KINDS`: ``tabular`` (one-hot of a state
        index), ``boxes`` (Barto's 162 cart-pole boxes), ``grid`` (uniform
        grid), ``tiles`` (tile coding, §3.4.9), ``hashed_tiles`` (tiles3-style
        hashed tilings), ``cmac`` (Albus's CMAC with the Fibonacci hash,
        §2.2.3 / §5.5.1), ``sections`` (Table 5.16) or ``prototypes`` (the
        nearest of given states, §4.3), or one of their aliases (``tile``, ``hashed``, ...;
        ``FeatureKind.aliases``).
    n_states:
        tabular: the number of states (observations are indices ``0 .. n_states−1``).
    low, high:
        grid, tiles, cmac: the box the grid covers, one bound per observation
        component (finite, ``low < high``). Observations outside are clipped.
    n_partitions:
        grid, tiles: ``N_p``, intervals per dimension; cmac: the sections per variable.
    n_tilings:
        tiles, hashed_tiles: ``N_t``, the number of tilings (= active features);
        cmac: ``m_n``, the neighbours (layers) an input activates.
    scale:
        hashed_tiles: tiles per unit of each observation component (a tile is
        ``1/scale[j]`` wide), as tiles3 is called with ``obs · scale``;
        prototypes: what each component is multiplied by before distances are
        taken (the EBP's distance scaling, §4.1.2).
    table_size:
        hashed_tiles, cmac: the size ``m`` of the physical memory the tiles
        are hashed into (≤ 2^31 − 1).
    states:
        prototypes: the prototype states, one row of ``dim`` numbers each (``N ≥ 1`` rows, finite); an
        observation's one active feature is the index of its nearest (:func:`amrls.features.encoders.prototypes`).
    edges:
        sections: per observation component, its increasing section
        boundaries ``(e_0, …, e_n)`` (n sections, ``[e_c, e_(c+1))``, the last
        closed; outside ``[e_0, e_n]`` clipped), :func:`amrls.features.encoders.sections`.
    offsets:
        tiles only, optional: ``uniform`` (the default, ``None``: tiling t shifted by
        t/N_t of a tile in every dimension, §3.4.9) or ``asymmetric`` (Sutton's
        tiles3: t·(1, 3, 5, …)/N_t, see :func:`~amrls.features.encoders.tile_code`).

    Parameters a kind does not use (``FeatureKind.params``) must be left at ``None``.
    """

    kind: str
    n_states: int | None = None
    low: tuple[float, ...] | None = None
    high: tuple[float, ...] | None = None
    n_partitions: int | None = None
    n_tilings: int | None = None
    scale: tuple[float, ...] | None = None
    table_size: int | None = None
    edges: tuple[tuple[float, ...], ...] | None = None
    offsets: str | None = None
    states: tuple[tuple[float, ...], ...] | None = None

    def __post_init__(self) -> None:  # noqa: C901  (a list of checks, one per kind)
        kind = resolve_kind(self.kind)
        object.__setattr__(self, "kind", kind)
        params = FEATURE_KINDS[kind].params
        if self.offsets is not None:  # optional, so not one of the kind's (required) params
            if kind != "tiles":
                raise ValueError(f"offsets are a setting of tiles maps, not of a {kind} map")
            if self.offsets not in TILE_OFFSETS:
                raise ValueError(f"unknown tile offsets {self.offsets!r}; choose one of {', '.join(TILE_OFFSETS)}")
            if self.offsets == "uniform":
                object.__setattr__(self, "offsets", None)  # the default, described as before
        given = {f.name for f in fields(self) if f.name not in ("kind", "offsets") and getattr(self, f.name) is not None}
        extra = given - set(params)
        if extra:
            hint = ""
            if kind == "grid" and "n_tilings" in extra:
                hint = " (a grid is one tiling: use kind='tiles' for several)"
            takes = ", ".join(sorted(params)) or "no parameters"
            raise ValueError(f"a {kind} feature map does not take {', '.join(sorted(extra))}{hint}; it takes {takes}")
        missing = set(params) - given
        if missing:
            raise ValueError(f"a {kind} feature map needs {', '.join(sorted(missing))}")

        if "n_states" in params:
            object.__setattr__(self, "n_states", _positive_int("n_states", self.n_states, MAX_FEATURES))
        if "low" in params:
            low, high = _vector("low", self.low), _vector("high", self.high)
            if len(low) != len(high):
                raise ValueError(f"low has {len(low)} components but high has {len(high)}")
            bad = [j for j in range(len(low)) if not low[j] < high[j]]
            if bad:
                j = bad[0]
                raise ValueError(f"need low < high in every dimension; dimension {j} has low={low[j]} ≥ high={high[j]}")
            object.__setattr__(self, "low", low)
            object.__setattr__(self, "high", high)
        if "n_partitions" in params:
            object.__setattr__(self, "n_partitions", _positive_int("n_partitions", self.n_partitions))
        if "n_tilings" in params:
            object.__setattr__(self, "n_tilings", _positive_int("n_tilings", self.n_tilings))
        if "scale" in params:
            scale = _vector("scale", self.scale)
            if any(s <= 0 for s in scale):
                what = "the distance scaling" if kind == "prototypes" else "scale (tiles per unit)"
                raise ValueError(f"{what} must be > 0 in every dimension, got {list(scale)}")
            object.__setattr__(self, "scale", scale)
        if "table_size" in params:
            object.__setattr__(
                self, "table_size", _positive_int("table_size", self.table_size, enc.MAX_TABLE_SIZE)
            )
        if "edges" in params:
            object.__setattr__(self, "edges", _edges(self.edges))
        if "states" in params:
            points = _prototypes(self.states, len(self.scale))
            object.__setattr__(self, "states", tuple(tuple(row) for row in points.tolist()))
            # the encoder's parameter row, built once: Python encoding reads it every step (greedy flights)
            floats = np.concatenate([np.asarray(self.scale), points.reshape(-1)])
            floats.flags.writeable = False
            object.__setattr__(self, "_prototype_floats", floats)
        if ("n_partitions" in params or "edges" in params) and self.n_features > MAX_FEATURES:  # N_p^d grows fast; a hash has table_size
            raise ValueError(
                f"this {kind} map has {self.n_features} features, more than the {MAX_FEATURES} a learner can index "
                f"(int32 traces); use fewer partitions or kind='hashed_tiles' with a table_size"
            )

    # -- sizes --------------------------------------------------------------------------------
    @property
    def kind_code(self) -> int:
        """The integer code of :func:`amrls.features.encoders.encode` (``TABULAR`` … ``HASHED_TILES``)."""
        return FEATURE_KINDS[self.kind].code

    @property
    def dim(self) -> int:
        """How many observation components the map reads (tabular: 1 index; boxes: x, ẋ, θ, θ̇)."""
        if self.kind == "tabular":
            return 1
        if self.kind == "boxes":
            return CARTPOLE_DIM
        if self.kind == "sections":
            return len(self.edges)
        if self.kind == "prototypes":
            return len(self.scale)
        return len(self.scale if self.kind == "hashed_tiles" else self.low)

    @property
    def n_features(self) -> int:
        """The total number of features (columns of ``W``).

        tabular ``n_states``; boxes 162; grid ``N_p^d``; tiles ``N_t·(N_p+1)^d``
        (see :func:`amrls.features.encoders.tile_code`); hashed_tiles and cmac ``table_size``.
        """
        if self.kind == "tabular":
            return self.n_states
        if self.kind == "boxes":
            return enc.N_BOXES
        if self.kind == "grid":
            return self.n_partitions ** self.dim
        if self.kind == "tiles":
            return self.n_tilings * (self.n_partitions + 1) ** self.dim
        if self.kind == "sections":
            return math.prod(len(e) - 1 for e in self.edges)
        if self.kind == "prototypes":
            return len(self.states)
        return self.table_size

    @property
    def n_active(self) -> int:
        """The most features one observation activates: 1, or ``n_tilings`` for tilings."""
        return self.n_tilings if "n_tilings" in FEATURE_KINDS[self.kind].params else 1

    @property
    def label(self) -> str:
        if self.kind == "tabular":
            return f"tabular({self.n_states})"
        if self.kind == "boxes":
            return "boxes(162)"
        if self.kind == "grid":
            return f"grid(N_p={self.n_partitions})"
        if self.kind == "tiles":
            return f"tiles(N_t={self.n_tilings}, N_p={self.n_partitions}{', asymmetric' if self.offsets else ''})"
        if self.kind == "sections":
            return "sections(" + "×".join(str(len(e) - 1) for e in self.edges) + ")"
        if self.kind == "prototypes":
            return f"prototypes({len(self.states)})"
        if self.kind == "cmac":
            return f"cmac(m_n={self.n_tilings}, sections={self.n_partitions}, m={self.table_size})"
        return f"hashed_tiles(N_t={self.n_tilings}, m={self.table_size})"

    # -- the compiled form --------------------------------------------------------------------
    def param_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(int_params, float_params)`` for :func:`amrls.features.encoders.encode`.

        ``int_params`` (int64, length ``N_INT_PARAMS = 5``): ``[d, N_p, N_t, size, offsets]``
        with ``d = dim``, ``N_p = n_partitions`` (0 when unused), ``N_t = n_active``
        and ``size = n_states`` (tabular) or ``table_size`` (hashed_tiles, cmac), else 0.
        ``float_params`` (float64): ``low + high`` (length 2d) for grid, tiles and cmac,
        ``scale`` (length d) for hashed_tiles, ``[n_0, e_0 … e_n0, n_1, …]`` for sections
        (:func:`amrls.features.encoders.sections`), ``scale`` then the prototypes row by row (length
        d + N·d) for prototypes, a single 0 for tabular and boxes.
        """
        ints = np.zeros(enc.N_INT_PARAMS, dtype=np.int64)
        ints[enc.I_DIM] = self.dim
        ints[enc.I_N_PARTITIONS] = self.n_partitions or 0
        ints[enc.I_N_TILINGS] = self.n_active
        ints[enc.I_SIZE] = self.n_states or self.table_size or (self.states and len(self.states)) or 0
        ints[enc.I_OFFSETS] = TILE_OFFSETS[self.offsets or "uniform"]
        if self.states is not None:
            floats = self._prototype_floats.copy()
        elif self.low is not None:
            floats = np.array(self.low + self.high, dtype=np.float64)
        elif self.scale is not None:
            floats = np.array(self.scale, dtype=np.float64)
        elif self.edges is not None:
            floats = np.array([v for e in self.edges for v in (len(e) - 1, *e)], dtype=np.float64)
        else:
            floats = np.zeros(1)
        return ints, floats

    # -- encoding in Python -------------------------------------------------------------------
    def _observation(self, obs) -> np.ndarray:
        if self.kind == "tabular":
            index = np.asarray(obs)
            if index.size != 1:
                raise ValueError(f"a tabular map encodes one state index, got an observation of shape {index.shape}")
            value = index.reshape(()).item()
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not float(value).is_integer():
                raise ValueError(f"observation {obs!r} is not a state index")
            if not 0 <= value < self.n_states:
                raise ValueError(f"state index {int(value)} is outside 0..{self.n_states - 1}")
            return np.array([float(value)])
        try:
            array = np.asarray(obs, dtype=np.float64).ravel()
        except (TypeError, ValueError):
            raise ValueError(f"observation must be numbers, got {obs!r}") from None
        if array.size != self.dim:
            raise ValueError(f"observation has {array.size} components, this {self.kind} map expects {self.dim}")
        if np.isnan(array).any():
            raise ValueError(f"observation contains NaN: {array.tolist()}")
        return np.ascontiguousarray(array)

    def encode(self, obs) -> np.ndarray:
        """The active feature indices of ``obs`` (int64, length ≤ ``n_active``).

        Invalid observations (wrong length, NaN, a tabular index out of range)
        raise ``ValueError``. For ``boxes`` a state outside Barto's boxes (the
        cart-pole has failed: |x| > 2.4 or |θ| > 12°) gives an empty array, i.e.
        Q = 0 as at a terminal state. With ``hashed_tiles`` two tilings may hash
        to the same index; it is then listed twice (as tiles3 would).
        """
        x = self._observation(obs)
        out = np.zeros(self.n_active, dtype=np.int64)
        if self.kind == "tabular":
            count = enc.tabular(x[0], self.n_states, out)
        elif self.kind == "boxes":
            count = enc.boxes_162(x[0], x[1], x[2], x[3], out)
        elif self.kind == "grid":
            low, high = np.array(self.low), np.array(self.high)
            count = enc.uniform_grid(x, low, high, self.n_partitions, out)
        elif self.kind == "tiles":
            low, high = np.array(self.low), np.array(self.high)
            count = enc.tile_code(x, low, high, self.n_tilings, self.n_partitions, out,
                                  TILE_OFFSETS[self.offsets or "uniform"])
        elif self.kind == "cmac":
            low, high = np.array(self.low), np.array(self.high)
            count = enc.cmac(x, low, high, self.n_tilings, self.n_partitions, self.table_size, out)
        elif self.kind == "sections":
            count = enc.sections(x, self.dim, self.param_arrays()[1], out)
        elif self.kind == "prototypes":
            count = enc.prototypes(x, self.dim, self.n_features, self._prototype_floats, out)
        else:
            count = enc.hashed_tiles(x, np.array(self.scale), self.n_tilings, self.table_size, out)
        if count < 0:  # cannot happen: out is sized from n_active
            raise RuntimeError(f"{self.kind} encoder rejected its output buffer")
        return out[:count]

    __call__ = encode

    # -- plain data ---------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The map as plain data (JSON/TOML): ``kind`` plus the parameters it uses."""
        data: dict = {"kind": self.kind}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("edges", "states") and value is not None:
                data[f.name] = [list(e) for e in value]
            elif f.name != "kind" and value is not None:
                data[f.name] = list(value) if isinstance(value, tuple) else value
        return data

    @classmethod
    def from_dict(cls, data: dict) -> "FeatureMap":
        """Build a map from plain data; unknown keys are errors."""
        if not isinstance(data, dict) or "kind" not in data:
            raise ValueError(f"a feature map description needs a 'kind', got {data!r}")
        allowed = {f.name for f in fields(cls)}
        unknown = set(data) - allowed
        if unknown:
            raise ValueError(
                f"unknown feature map setting(s): {', '.join(sorted(unknown))}; allowed: {', '.join(sorted(allowed))}"
            )
        return _build(data["kind"], {k: v for k, v in data.items() if k != "kind"})

    # -- constructors -------------------------------------------------------------------------
    @classmethod
    def tabular(cls, n_states: int) -> "FeatureMap":
        return cls("tabular", n_states=n_states)

    @classmethod
    def boxes(cls) -> "FeatureMap":
        return cls("boxes")

    @classmethod
    def grid(cls, low, high, n_partitions: int) -> "FeatureMap":
        return cls("grid", low=low, high=high, n_partitions=n_partitions)

    @classmethod
    def tiles(cls, low, high, n_partitions: int, n_tilings: int, offsets: str | None = None) -> "FeatureMap":
        return cls("tiles", low=low, high=high, n_partitions=n_partitions, n_tilings=n_tilings, offsets=offsets)

    @classmethod
    def hashed_tiles(cls, scale, n_tilings: int, table_size: int) -> "FeatureMap":
        return cls("hashed_tiles", scale=scale, n_tilings=n_tilings, table_size=table_size)

    @classmethod
    def cmac(cls, low, high, n_partitions: int, n_tilings: int, table_size: int) -> "FeatureMap":
        """Albus's CMAC: ``n_tilings`` = m_n neighbours over ``n_partitions`` sections, ``table_size`` = m."""
        return cls("cmac", low=low, high=high, n_partitions=n_partitions, n_tilings=n_tilings, table_size=table_size)

    @classmethod
    def sections(cls, edges) -> "FeatureMap":
        """Each variable cut at its own boundaries: ``edges[j] = (e_0, …, e_n)`` for component j (Table 5.16)."""
        return cls("sections", edges=edges)

    @classmethod
    def prototypes(cls, states, scale) -> "FeatureMap":
        """One cell per prototype state (``states (N, d)``), an observation's the nearest after ``× scale``
        (§4.3's table whose states are the exemplars'; :func:`amrls.evolution.cloning.clone_prototypes`)."""
        return cls("prototypes", states=states, scale=scale)

    @property
    def conceptual_size(self) -> int:
        """cmac: the conceptual memory M = m_n·(sections + 1)^d (addresses 1..M); other kinds: ``n_features``."""
        if self.kind == "cmac":
            return self.n_tilings * (self.n_partitions + 1) ** self.dim
        return self.n_features


class CompiledFeatures(NamedTuple):
    """One feature map per learner, as the arrays the compiled dispatcher reads.

    ``kinds (m,)`` int64, ``int_params (m, N_INT_PARAMS)`` int64, ``float_params
    (m, P)`` float64 (rows zero-padded to the longest), ``n_features (m,)`` and
    ``n_active (m,)`` int64. Learner i featurizes with
    ``encode(kinds[i], int_params[i], float_params[i], obs, features[i])``; a
    shared ``W`` needs ``n_features.max()`` columns and ``features`` needs
    ``n_active.max()`` of them. ``first_copy (m,)`` int64: the lowest learner
    index whose map is learner i's (the same kind and parameters), so that
    :func:`~amrls.features.encoders.encode_learners` encodes a map the
    learners share once and copies it (an AMRLS usually shares one).
    """

    kinds: np.ndarray
    int_params: np.ndarray
    float_params: np.ndarray
    n_features: np.ndarray
    n_active: np.ndarray
    first_copy: np.ndarray


def compile_feature_maps(maps) -> CompiledFeatures:
    """Stack the parameter arrays of several feature maps (one per learner) for a compiled loop."""
    maps = tuple(maps)
    if not maps or not all(isinstance(fm, FeatureMap) for fm in maps):
        raise ValueError("compile_feature_maps needs a non-empty sequence of FeatureMap instances")
    rows = [fm.param_arrays() for fm in maps]
    width = max(floats.size for _, floats in rows)
    float_params = np.zeros((len(maps), width))
    for i, (_, floats) in enumerate(rows):
        float_params[i, : floats.size] = floats
    kinds = np.array([fm.kind_code for fm in maps], dtype=np.int64)
    int_params = np.stack([ints for ints, _ in rows])
    first_copy = [next(j for j in range(i + 1) if kinds[j] == kinds[i] and np.array_equal(int_params[j], int_params[i])
                       and np.array_equal(float_params[j], float_params[i])) for i in range(len(maps))]
    return CompiledFeatures(
        kinds=kinds,
        int_params=int_params,
        float_params=float_params,
        n_features=np.array([fm.n_features for fm in maps], dtype=np.int64),
        n_active=np.array([fm.n_active for fm in maps], dtype=np.int64),
        first_copy=np.array(first_copy, dtype=np.int64),
    )


class CmacCollisions(NamedTuple):
    """How a CMAC's hash shares physical cells (:func:`cmac_collisions`).

    ``conceptual`` M and ``physical`` m memory sizes; ``used`` the physical
    cells some conceptual cell maps to; ``collision_rate`` the fraction of the
    M conceptual cells that share their physical cell with another (0 for an
    injective map; at least ``2(M − m)/M`` when M > m); ``random_rate`` that
    fraction expected of a uniformly random hash, ``1 − (1 − 1/m)^(M−1)``;
    ``input_rate`` the fraction of inputs (a grid of points spread over the
    box) two of whose m_n active cells share a physical cell.
    """

    conceptual: int
    physical: int
    used: int
    collision_rate: float
    random_rate: float
    input_rate: float


def cmac_collisions(fmap: FeatureMap, points_per_dim: int = 35) -> CmacCollisions:
    """Count the collisions of a ``cmac`` map's Fibonacci hash over its whole conceptual memory (§5.5.1).

    An m that is too small "maps more than one input into the same physical
    memory and lowers the accuracy of mapping" (§2.2.3): this says how much.
    ``points_per_dim`` inputs per variable (evenly inside the box) for ``input_rate``.
    """
    if fmap.kind != "cmac":
        raise ValueError(f"cmac_collisions needs a cmac feature map, got {fmap.kind}")
    M, m = fmap.conceptual_size, fmap.table_size
    images = np.array([enc.multiplicative_hash(np.uint64(k), enc.FIBONACCI_NEAREST, m) for k in range(1, M + 1)],
                      dtype=np.int64)
    counts = np.bincount(images, minlength=m)
    shared = int((counts[images] > 1).sum())
    axes = [np.linspace(lo, hi, points_per_dim + 2)[1:-1] for lo, hi in zip(fmap.low, fmap.high)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, fmap.dim)
    inner = sum(len(set(fmap.encode(x).tolist())) < fmap.n_tilings for x in grid)
    return CmacCollisions(M, m, int((counts > 0).sum()), shared / M, 1.0 - (1.0 - 1.0 / m) ** (M - 1),
                          inner / len(grid))


def _edges(value) -> tuple[tuple[float, ...], ...]:
    """Validate a sections map's boundaries: one increasing, finite sequence of ≥ 2 numbers per component."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) == 0:
        raise ValueError(f"edges must be one sequence of boundaries per observation component, got {value!r}")
    edges = []
    for j, e in enumerate(value):
        e = _vector(f"edges[{j}]", e)
        if len(e) < 2 or any(not a < b for a, b in zip(e, e[1:])):
            raise ValueError(f"edges[{j}] must be at least 2 increasing boundaries, got {list(e)}")
        edges.append(e)
    return tuple(edges)


def _prototypes(value, d: int) -> np.ndarray:
    """Validate a prototypes map's states: ``(N, d)`` finite numbers, ``N ≥ 1``; one line naming the fault."""
    try:
        points = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"prototype states must be rows of {d} numbers") from None
    if points.ndim != 2 or points.shape[0] == 0 or points.shape[1] != d:
        raise ValueError(f"prototype states must be a non-empty (N, {d}) array (the scale has {d} components), "
                         f"got shape {points.shape}")
    if not np.isfinite(points).all():
        bad = int(np.argwhere(~np.isfinite(points))[0, 0])
        raise ValueError(f"prototype states must be finite; state {bad} is {points[bad].tolist()}")
    return points


def _build(kind: str, params: dict) -> FeatureMap:
    allowed = {f.name for f in fields(FeatureMap)} - {"kind"}
    unknown = set(params) - allowed
    if unknown:
        raise ValueError(
            f"unknown feature map setting(s): {', '.join(sorted(unknown))}; allowed: {', '.join(sorted(allowed))}"
        )
    return FeatureMap(kind, **params)


# -- from a Gymnasium space ---------------------------------------------------------------------
def _declared(values: np.ndarray) -> np.ndarray:
    """Bounds as declared: a float32 space's 0.07 is read as 0.07, not 0.07000000029802322."""
    if values.dtype == np.float32:
        return np.array([float(np.format_float_positional(v, unique=True, trim="-")) if np.isfinite(v) else float(v)
                         for v in values])
    return values.astype(np.float64)


def feature_map_for_box(space, kind: str, **params) -> FeatureMap:  # noqa: C901  (a list of checks, one per kind)
    """A feature map over a Gymnasium observation space.

    ``space`` is a 1-D ``gymnasium.spaces.Box`` (or a ``Discrete`` space for
    ``kind='tabular'``). For ``grid`` and ``tiles`` the box is the space's bounds
    unless ``low`` and ``high`` are given; for ``hashed_tiles`` pass ``scale``, or
    ``n_partitions`` to get ``scale = n_partitions / (high − low)`` (tiles of the
    same width as a grid of ``n_partitions``) from the bounds. A space with an
    infinite bound (CartPole's velocities) needs explicit finite ``low`` and
    ``high`` (e.g. the range the state actually visits). ``boxes`` needs the
    4-component cart-pole observation (x, ẋ, θ, θ̇) and takes no parameters.
    Every other keyword goes to :class:`FeatureMap`.
    """
    from gymnasium import spaces

    kind = resolve_kind(kind)
    if isinstance(space, spaces.Discrete):
        if kind != "tabular":
            raise ValueError(f"a Discrete space is a state index: use kind='tabular', not {kind!r}")
        if int(space.start) != 0:
            raise ValueError(f"a tabular map needs states numbered from 0; this Discrete space starts at {space.start}")
        params.setdefault("n_states", int(space.n))
        return _build(kind, params)
    if not isinstance(space, spaces.Box):
        raise ValueError(f"feature_map_for_box needs a gymnasium Box (or Discrete) space, got {space!r}")
    if len(space.shape) != 1:
        raise ValueError(f"feature_map_for_box needs a 1-D Box, got shape {space.shape}; flatten the observation first")
    d = space.shape[0]
    if kind == "tabular":
        raise ValueError("a Box observation is not a state index: use kind='grid' to discretize it")
    if kind == "boxes":
        if d != CARTPOLE_DIM:
            raise ValueError(f"Barto's boxes read the cart-pole state (x, ẋ, θ, θ̇); this space has {d} components")
        return _build(kind, params)
    if kind in ("sections", "prototypes"):  # its boundaries (or states) are its own, not the space's
        fmap = _build(kind, params)
        if fmap.dim != d:
            raise ValueError(f"the map reads {fmap.dim} components but the observation space has {d}")
        return fmap

    low = params.pop("low", None)
    high = params.pop("high", None)
    space_low, space_high = _declared(np.asarray(space.low)), _declared(np.asarray(space.high))
    low = space_low if low is None else np.asarray(_vector("low", low))
    high = space_high if high is None else np.asarray(_vector("high", high))
    for name, bound in (("low", low), ("high", high)):
        if bound.shape != (d,):
            raise ValueError(f"{name} has {bound.size} components but the observation space has {d}")
    unbounded = [j for j in range(d) if not (math.isfinite(low[j]) and math.isfinite(high[j]))]
    info = FEATURE_KINDS[kind]
    needs_bounds = "low" in info.params or ("scale" in info.from_space and "scale" not in params)
    if unbounded and needs_bounds:
        listing = ", ".join(f"{j} [{space_low[j]}, {space_high[j]}]" for j in unbounded)
        raise ValueError(
            f"the observation space is unbounded in dimension(s) {listing}; a {kind} map needs a finite box: "
            f"pass low=[...] and high=[...] (all {d} components) explicitly"
        )
    if "scale" in info.params:
        n_partitions = params.pop("n_partitions", None)
        if "scale" not in params:
            if n_partitions is None:
                raise ValueError("a hashed_tiles map needs scale (tiles per unit) or n_partitions (tiles across the box)")
            n_partitions = _positive_int("n_partitions", n_partitions)
            bad = [j for j in range(d) if not low[j] < high[j]]
            if bad:
                raise ValueError(f"need low < high in every dimension; dimension {bad[0]} has "
                                 f"low={low[bad[0]]} ≥ high={high[bad[0]]}")
            params["scale"] = tuple(n_partitions / (high[j] - low[j]) for j in range(d))
        elif n_partitions is not None:
            raise ValueError("give hashed_tiles either scale or n_partitions, not both")
        fmap = _build(kind, params)
    else:
        fmap = _build(kind, {"low": low, "high": high, **params})
    if fmap.dim != d:
        raise ValueError(f"the map reads {fmap.dim} components but the observation space has {d}")
    return fmap


def feature_map_for_space(space, kind: str, **settings) -> FeatureMap:
    """A feature map of ``kind`` with ``settings``; a box the kind can take from ``space`` comes from there
    unless the settings give it (``FeatureKind.from_space``). What ``amrls train --features`` and
    ``AMRLS(features=...)`` build."""
    kind = resolve_kind(kind)
    from_space = FEATURE_KINDS[kind].from_space
    if from_space and not set(from_space) & set(settings):
        return feature_map_for_box(space, kind, **settings)
    return FeatureMap.from_dict({"kind": kind, **settings})
