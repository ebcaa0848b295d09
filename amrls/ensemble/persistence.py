"""Saving and loading an :class:`~amrls.ensemble.AMRLSAgent`: ``PATH.npz`` (its learned arrays) and ``PATH.json``.

Never a pickle (:mod:`amrls.saved` writes and checks the pair). The json holds
the spec, the feature map (or tabular offset, or observation product), the
sizes, the seed, the episodes trained and the user's metadata; the npz what
learns and the training stream (``W``, ρ, the weights and their memory,
``rng``), so a loaded agent acts and goes on learning exactly as the saved one
would. Traces are not saved: every episode starts by clearing them.

Loading is a sequence of small readers, each of which checks one part of the
json and names the file and the part in a one-line ``ValueError``:
:func:`check_format`, :class:`_Meta` (sizes and counts), :func:`read_spec`,
:func:`read_feature_map`, :func:`read_observation`, :func:`read_metadata`,
then :func:`read_learned` for the arrays (each checked against the json before
it is decompressed, then for finite values).

Formats: version 2 (``kind`` ``amrls-agent``, ``format_version`` 2, an npz
checksum, ``rng`` saved) and the legacy version 1 (``format`` ``amrls-agent/1``,
no checksum, no ``rng``, the metadata at the json's top level) are read;
agents saved before the newer weight methods have a shorter weight memory,
padded with zeros (the new methods' starting statistics).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from amrls.ensemble.spec import EnsembleSpec
from amrls.saved import read_arrays, read_meta, write_saved
from amrls.utils.memory import require_memory
from amrls.weights.online import memory_size, old_memory_sizes

SAVE_KIND = "amrls-agent"  # the "kind" of a saved agent's json (amrls.saved)
SAVE_VERSION = 2  # 1: no kind, features in the caller's metadata; 2: kind, features, rng, npz checksum
LEGACY_FORMAT = "amrls-agent/1"  # version 1's "format" field
#: The learned arrays a saved agent holds (run 0's slice of its AgentState); version 1 lacks ``rng``.
ARRAYS = ("W", "rho", "weights", "weight_memory", "rng")
#: The json keys of version 1 that are the agent's own (the rest of its top level was the user's metadata).
_LEGACY_OWN_KEYS = frozenset({"format", "spec", "n_features", "n_actions", "n_active", "episodes_trained", "seed"})


def save_agent(agent, path, metadata: dict | None = None) -> Path:
    """Write ``agent`` as ``PATH.npz`` + ``PATH.json`` (see :meth:`AMRLSAgent.save`); returns the npz path."""
    if agent._custom_features:
        features = "custom"
    else:
        features = None if agent.feature_map is None else agent.feature_map.to_dict()
    agent.metadata.update(metadata or {})
    product = agent.observation_product
    meta = {
        "kind": SAVE_KIND,
        "format_version": SAVE_VERSION,
        "spec": agent.spec.to_dict(),
        "n_features": agent.n_features,
        "n_actions": agent.n_actions,
        "n_active": agent.n_active,
        "features": features,
        "observation_start": agent.observation_start,
        "observation_product": None if product is None else product.to_dict(),
        "episodes_trained": agent.episode,
        "seed": int(agent.seed),
        "metadata": agent.metadata,
    }
    return write_saved(path, {key: getattr(agent.state, key)[0] for key in ARRAYS}, meta)


def load_agent(cls, path, featurize=None):
    """Read an agent of class ``cls`` written by :func:`save_agent` (see :meth:`AMRLSAgent.load`)."""
    raw, npz_path, json_path = read_meta(path)
    legacy = check_format(raw, json_path)
    meta = _Meta(raw, json_path)
    n_features, n_actions, n_active = meta.count("n_features"), meta.count("n_actions"), meta.count("n_active", 1)
    seed, episodes = meta.count("seed", 0, 0), meta.count("episodes_trained", 0, 0)
    sha = raw.get("npz_sha256")
    if not legacy and not isinstance(sha, str):
        raise meta.corrupt("npz_sha256 missing")
    spec = read_spec(meta)
    feature_map = read_feature_map(meta, featurize, n_features, n_active)
    start, product = read_observation(meta, n_features)
    metadata = read_metadata(meta, legacy)
    if n_active > n_features:
        raise meta.corrupt(f"n_active ({n_active}) exceeds n_features ({n_features})")
    arrays = read_learned(npz_path, spec.m, n_features, n_actions, None if legacy else sha)
    agent = cls(spec, n_features, n_actions, seed=seed, featurize=featurize, n_active=n_active,
                feature_map=feature_map, observation_start=start, metadata=metadata, observation_product=product)
    for key, array in arrays.items():
        getattr(agent.state, key)[0][...] = array
    agent.episode = episodes
    return agent


def check_format(raw: dict, json_path: Path) -> bool:
    """Refuse a json that is not a saved agent of a version this amrls reads; returns whether it is version 1."""
    if raw.get("format") == LEGACY_FORMAT:
        return True
    if raw.get("kind") != SAVE_KIND:
        what = f"a saved {raw['kind']!r}, " if isinstance(raw.get("kind"), str) else ""
        raise ValueError(f"{json_path} is {what}not an amrls agent (kind {SAVE_KIND!r} expected)")
    version = raw.get("format_version")
    if version != SAVE_VERSION:
        newer = isinstance(version, int) and version > SAVE_VERSION
        raise ValueError(f"{json_path}: agent format version {version!r} "
                         f"{'is newer than this amrls reads' if newer else 'is unknown'} "
                         f"(this amrls reads {SAVE_VERSION})")
    return False


class _Meta:
    """A saved agent's json and where it came from, for the readers' checks and messages."""

    def __init__(self, raw: dict, json_path: Path):
        self.raw = raw
        self.json_path = json_path

    def get(self, key, default=None):
        return self.raw.get(key, default)

    def corrupt(self, what: str) -> ValueError:
        return ValueError(f"corrupt agent metadata {self.json_path}: {what}")

    def count(self, key: str, default=None, low: int = 1) -> int:
        """The json's ``key``: a whole number ≥ ``low`` (not a bool), or ``default`` when absent."""
        value = self.raw.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise self.corrupt(f"{key} must be an integer ≥ {low}, got {value!r}")
        return value


def read_spec(meta: _Meta) -> EnsembleSpec:
    """The agent's :class:`EnsembleSpec`, checked as any spec from plain data is."""
    try:
        return EnsembleSpec.from_dict(meta.get("spec"))
    except (ValueError, TypeError, AttributeError, KeyError) as exc:
        raise meta.corrupt(f"invalid spec: {exc}") from None


def read_feature_map(meta: _Meta, featurize, n_features: int, n_active: int):
    """The saved :class:`~amrls.features.FeatureMap` (None: tabular, or the caller's ``featurize`` replaces it).

    An agent trained with a ``featurize`` function of its own needs it again.
    """
    features = meta.get("features")
    if features == "custom":
        if featurize is None:
            raise ValueError(f"{meta.json_path}: this agent was trained with a featurize function of its own, which "
                             "is not saved; pass it again: AMRLSAgent.load(path, featurize=...)")
        return None
    if features is None:
        return None
    from amrls.features.maps import FeatureMap

    try:
        feature_map = FeatureMap.from_dict(features)
    except (ValueError, TypeError) as exc:
        raise meta.corrupt(f"invalid feature map: {exc}") from None
    if (feature_map.n_features, feature_map.n_active) != (n_features, n_active):
        raise meta.corrupt(f"feature map {feature_map.label} has {feature_map.n_features} features, "
                           f"the agent {n_features}")
    # The caller's function replaces the map's encoder (the behaviour of version 1).
    return None if featurize is not None else feature_map


def read_observation(meta: _Meta, n_features: int):
    """``(observation_start, observation_product)``: how a tabular observation becomes a state index."""
    start = meta.get("observation_start", 0)
    if isinstance(start, bool) or not isinstance(start, int):
        raise meta.corrupt(f"observation_start must be an integer, got {start!r}")
    product = meta.get("observation_product")
    if product is None:
        return start, None
    from amrls.spaces import DiscreteProduct

    try:
        product = DiscreteProduct.from_dict(product)
    except ValueError as exc:
        raise meta.corrupt(str(exc)) from None
    if product.n != n_features:
        raise meta.corrupt(f"the observation product has {product.n} states, the agent {n_features}")
    return start, product


def read_metadata(meta: _Meta, legacy: bool) -> dict:
    """The user's metadata: its own object, or (version 1) every top-level key that is not the agent's."""
    if legacy:
        return {k: v for k, v in meta.raw.items() if k not in _LEGACY_OWN_KEYS}
    metadata = meta.get("metadata", {})
    if not isinstance(metadata, dict):
        raise meta.corrupt(f"metadata must be an object, got {metadata!r}")
    return metadata


def read_learned(npz_path: Path, m: int, n_features: int, n_actions: int, sha: str | None) -> dict[str, np.ndarray]:
    """The learned arrays of an agent of ``m`` learners, checked: shapes, finite real values, weights ≥ 0, rng.

    ``sha`` is the npz checksum the json records (None: version 1, which has
    none and no ``rng``). Each array's header is checked against the expected
    shape before it is decompressed (:func:`amrls.saved.read_arrays`); a weight
    memory of an older layout is padded with zeros.
    """
    keys = ARRAYS if sha is not None else ARRAYS[:-1]
    expected = {"W": (m, n_actions + 1, n_features), "rho": (m,), "weights": (m,),
                "weight_memory": (memory_size(m),), "rng": (4,)}
    require_memory(8 * math.prod(expected["W"]), f"the saved agent {npz_path}'s table W {expected['W']}")
    shapes = {k: [expected[k]] for k in keys}
    old_sizes = old_memory_sizes(m)  # saved before the newer methods' blocks: padded below
    shapes["weight_memory"].extend((size,) for size in old_sizes)
    arrays = read_arrays(npz_path, keys, sha, shapes=shapes)
    memory = arrays["weight_memory"]
    if memory.shape[0] in old_sizes:
        arrays["weight_memory"] = np.concatenate([memory, np.zeros(memory_size(m) - memory.shape[0])])
    for key in keys:
        _check_array(npz_path, key, arrays[key], expected[key])
    if (arrays["weights"] < 0).any():  # as EnsembleSpec refuses them (WeightSpec.arrays)
        raise ValueError(f"corrupt saved agent {npz_path}: learner weights must be ≥ 0, got {arrays['weights']}")
    if "rng" in arrays and (arrays["rng"].dtype != np.uint64 or not arrays["rng"].any()):
        raise ValueError(f"corrupt saved agent {npz_path}: array rng must be 4 uint64 words, not all zero")
    return arrays


def _check_array(npz_path: Path, key: str, array: np.ndarray, shape: tuple) -> None:
    if array.shape != shape:
        raise ValueError(f"corrupt saved agent {npz_path}: array {key} has shape {array.shape}, expected {shape}")
    if array.dtype.kind not in "fiu" or not np.isfinite(array).all():
        raise ValueError(f"corrupt saved agent {npz_path}: array {key} must hold finite real numbers "
                         f"(dtype {array.dtype})")
