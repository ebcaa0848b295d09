"""Feature maps: an observation → a short list of active binary features (Eq. 2.9, §2.2.2, §3.4.9).

Compiled encoders live in :mod:`amrls.features.encoders` (``tabular``,
``boxes_162``, ``uniform_grid``, ``tile_code``, ``hashed_tiles`` and the
dispatcher ``encode``); :class:`FeatureMap` describes one map in Python and
lowers it to the dispatcher's arrays; :data:`FEATURE_KINDS` names the kinds,
their parameters and aliases. See docs/features.md.
"""

from amrls.features.encoders import (
    BOXES,
    GRID,
    HASHED_TILES,
    I_DIM,
    I_N_PARTITIONS,
    I_N_TILINGS,
    I_SIZE,
    N_BOXES,
    N_INT_PARAMS,
    TABULAR,
    TILES,
    boxes_162,
    encode,
    hashed_tiles,
    tabular,
    tile_code,
    uniform_grid,
)
from amrls.features.maps import (
    FEATURE_KINDS,
    KIND_ALIASES,
    KIND_CODES,
    KINDS,
    MAX_FEATURES,
    VECTOR_PARAMS,
    CompiledFeatures,
    FeatureKind,
    FeatureMap,
    compile_feature_maps,
    feature_map_for_box,
    resolve_kind,
)

__all__ = [
    "BOXES",
    "FEATURE_KINDS",
    "GRID",
    "HASHED_TILES",
    "I_DIM",
    "I_N_PARTITIONS",
    "I_N_TILINGS",
    "I_SIZE",
    "KINDS",
    "KIND_ALIASES",
    "KIND_CODES",
    "MAX_FEATURES",
    "N_BOXES",
    "N_INT_PARAMS",
    "TABULAR",
    "TILES",
    "VECTOR_PARAMS",
    "CompiledFeatures",
    "FeatureKind",
    "FeatureMap",
    "boxes_162",
    "compile_feature_maps",
    "encode",
    "feature_map_for_box",
    "hashed_tiles",
    "resolve_kind",
    "tabular",
    "tile_code",
    "uniform_grid",
]
