"""A fuzz suite over the saved-object format: damaged agents and GARL policies given to ``amrls evaluate``.

Each example starts from a real saved pair (an agent from ``amrls train``, a
policy from ``amrls evolve``) and damages it the ways files get damaged or
forged: a JSON field set to a wrong type or value, removed or added; an array
member replaced (another shape or dtype, NaN, negative, empty), dropped or
added; bytes cut off or flipped. Most examples then write the npz's true
checksum into the json, as a forger would, so that the loader's checks behind
the checksum are reached too. The outcome must be a JSON summary or exit 2
with one ``amrls: error:`` line; never a traceback, never a file written, and
never a module imported because a file named it (an ``evilmod.py`` lies
beside every agent and leaves a mark when imported).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from amrls.cli import main
from test_fuzz import PYTHON_INTERNAL, VALUES

FUZZ = settings(max_examples=150, derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

#: Imported only if a loader imports what a file names; then it leaves IMPORTED beside it.
EVIL_MODULE = "from pathlib import Path\nPath(__file__).with_name('IMPORTED').write_text('ran')\n"
ENV_IDS = ["evilmod:amrls/Maze-v0", "evilmod:Env", "amrls/Maze-v0", "CartPole-v1", "cartpole", "os:system", "",
           "amrls/Maze-v99", "../evilmod"]


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    """The bytes of one saved agent and one saved GARL policy: ``{kind: (json text, npz bytes)}``."""
    folder = tmp_path_factory.mktemp("originals")
    assert main(["train", "--env", "amrls/Maze-v0", "--learner", "q", "--learner", "sarsa", "--episodes", "2",
                 "--max-steps", "50", "--save", str(folder / "agent")]) == 0
    assert main(["evolve", "--env", "cartpole", "--policy", "ebp", "--exemplars", "4", "--generations", "1",
                 "--population", "4", "--max-steps", "50", "--save", str(folder / "policy")]) == 0
    return {kind: ((folder / f"{kind}.json").read_text(), (folder / f"{kind}.npz").read_bytes())
            for kind in ("agent", "policy")}


def _key_paths(document, prefix=()):
    """Every path of keys (and list positions) into a JSON document."""
    yield prefix
    if isinstance(document, dict):
        for key, value in document.items():
            yield from _key_paths(value, prefix + (key,))
    elif isinstance(document, list):
        for i, value in enumerate(document):
            yield from _key_paths(value, prefix + (i,))


def _edit_json(document, path, op, value):
    """``document`` with the node at ``path`` set to ``value``, deleted, or given a bogus sibling key."""
    if not path:
        return value if op == "set" else document
    parent = document
    for key in path[:-1]:
        parent = parent[key]
    last = path[-1]
    if op == "set":
        parent[last] = value
    elif op == "delete":
        del parent[last]
    elif isinstance(parent, dict):
        parent["bogus"] = value
    return document


ARRAYS = st.one_of(
    hnp.arrays(st.sampled_from([np.float64, np.float32, np.int64, np.uint64, np.int8, np.bool_, np.complex128]),
               hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=5)),
    st.sampled_from([np.full(4, np.nan), np.array([-1.0, 2.0]), np.zeros(4, np.uint64), np.array(["abc"]),
                     np.zeros((1, 5, 100)), np.full((2,), np.inf), np.array([1e308, -1e308])]),
)
NPZ_EDITS = st.lists(st.tuples(st.sampled_from(["W", "rho", "weights", "weight_memory", "rng", "genome", "scale",
                                                "bogus"]),
                               st.sampled_from(["replace", "delete"]), ARRAYS), max_size=2)
JSON_VALUE = st.one_of(VALUES, st.sampled_from(ENV_IDS), st.just(10**12), st.just(-1), st.just(None))


def _rewrite_npz(raw: bytes, edits) -> bytes:
    with np.load(io.BytesIO(raw), allow_pickle=False) as data:
        arrays = {key: data[key] for key in data.files}
    for key, op, array in edits:
        if op == "delete":
            arrays.pop(key, None)
        else:
            arrays[key] = array
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return buffer.getvalue()


DAMAGE = st.fixed_dictionaries({
    "kind": st.sampled_from(["agent", "policy"]),
    "json_edits": st.lists(st.tuples(st.integers(0, 10**6), st.sampled_from(["set", "delete", "add"]), JSON_VALUE),
                           max_size=3),
    "npz_edits": NPZ_EDITS,
    "bytes": st.one_of(st.none(), st.tuples(st.sampled_from(["cut", "flip"]), st.floats(0, 1))),
    "resign": st.sampled_from([True, True, True, False]),  # mostly forged: the checks behind the checksum
})


def _damaged_pair(original, damage):
    """The json text and npz bytes of ``original`` after ``damage`` (see the module docstring)."""
    text, raw = original
    document = json.loads(text)
    for index, op, value in damage["json_edits"]:
        paths = [p for p in _key_paths(document) if p and p[-1] != "npz_sha256"]
        if paths:
            document = _edit_json(document, paths[index % len(paths)], op, value)
    if damage["npz_edits"]:
        raw = _rewrite_npz(raw, damage["npz_edits"])
    if damage["bytes"] is not None:
        how, where = damage["bytes"]
        at = int(where * (len(raw) - 1))
        raw = raw[:at] if how == "cut" else raw[:at] + bytes([raw[at] ^ 0x5A]) + raw[at + 1:]
    if damage["resign"] and isinstance(document, dict):
        document["npz_sha256"] = hashlib.sha256(raw).hexdigest()
    return json.dumps(document), raw


@FUZZ
@given(DAMAGE)
def test_damaged_saved_files(capsys, tmp_path_factory, originals, damage):
    folder = tmp_path_factory.mktemp("damaged")
    text, raw = _damaged_pair(originals[damage["kind"]], damage)
    (folder / "saved.json").write_text(text)
    (folder / "saved.npz").write_bytes(raw)
    (folder / "evilmod.py").write_text(EVIL_MODULE)
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    here = os.getcwd()
    os.chdir(folder)  # where a forged `evilmod:…` id would find its module
    sys.path.insert(0, str(folder))
    try:
        code = main(["evaluate", "saved", "--episodes", "1", "--max-steps", "5"])
    finally:
        sys.path.remove(str(folder))
        os.chdir(here)
    out, err = capsys.readouterr()
    event("evaluated" if code == 0 else f"refused: {err.split(':')[2].strip()[:40] if err.count(':') > 2 else err}")
    assert "Traceback" not in out + err
    if code == 0:
        json.loads(out)
    else:
        assert code == 2, (code, err)
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("amrls: error: "), err
        assert not any(phrase in err for phrase in PYTHON_INTERNAL), f"a message in Python's words: {err}"
    assert "evilmod" not in sys.modules, "a module named by a saved file was imported"
    assert {p.name: p.read_bytes() for p in Path(folder).iterdir()} == before, "evaluate wrote or changed a file"
