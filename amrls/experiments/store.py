"""Finished studies on disk: written atomically as each one ends, reused by the next ``reproduce`` with the same arguments.

Layout under ``reproduce``'s ``out`` folder::

    studies/KEY/records.npz    every per-run array of every condition (NumPy, no pickles)
    studies/KEY/episodes.csv   one row per (condition, run, episode): steps, return, success
    studies/KEY/runs.csv       one row per (condition, run): the run's CPU seconds
    studies/KEY/study.json     condition labels, record types and descriptions, each condition's manifest
                               (arrays' shapes and dtypes, a SHA-256: :func:`manifest`), and the cache key
    ID/episodes.csv, runs.csv  links to the files of the study the experiment reads
                               (ID/KEY.episodes.csv, ID/KEY.runs.csv when it reads several)

Each file is written to a temporary name in the same folder and moved into place
with :func:`os.replace`, ``study.json`` last: a study whose ``study.json`` is
there is complete, and a crash or Ctrl-C in the middle of writing leaves the
previous complete version or none, never half a file.

The cache key (:func:`study_key`) is everything that determines a study's
records: its key, ``runs``, ``seed``, a description of every condition (the
runner and each of its arguments, arrays by their SHA-256: :func:`describe`)
and a fingerprint of the code (:func:`code_fingerprint`: every source file of
the ``amrls`` package, its version, NumPy's and numba's). A study is reused
only when the stored key equals the new one, so an edit of any setting or of
any line of the package recomputes it; ``jobs`` is not in the key, since the
records do not depend on it (:mod:`amrls.experiments.base`, "Random streams").

A stored study (and each chunk, :mod:`amrls.experiments.chunks`) is checked
against its manifest before it is used (:func:`read_records`); one that
disagrees or cannot be read is computed again with one :class:`StoreWarning`.
"""

from __future__ import annotations

import csv
import dataclasses
import enum
import functools
import hashlib
import importlib
import json
import os
import shutil
import warnings
import zipfile
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

STUDIES_DIR = "studies"
"""The folder under ``out`` that holds one folder per finished study."""
FORMAT = 1
"""Version of the files' layout; a change makes older caches stale."""


class Unstorable(ValueError):
    """A study's conditions or records cannot be described or stored; it runs, but is not cached."""


class StoreWarning(UserWarning):
    """A stored study or chunk that is not used (damaged, edited, or unverifiable): it is computed again."""


class Damaged(ValueError):
    """A stored file disagrees with its manifest or its name (the reason, one line)."""


NON_NEGATIVE = frozenset({"steps", "episodes", "test_steps", "evaluations", "garl_generations", "garl_evaluations",
                          "cloned_cells", "cloned_pairs", "cpu_seconds", "run_index"})
"""Per-run arrays that count something (or measure CPU time): a negative entry marks an edited file."""
MAX_META_CHARS = 1 << 20
"""The longest a stored JSON string member (a chunk's ``meta``, a study's ``digest``) may be."""


def refuse(path: Path, reason: str) -> None:
    """Say in one :class:`StoreWarning` line that ``path`` is not used, and why; the caller computes it again."""
    warnings.warn(f"{path}: {' '.join(str(reason).split())}; computing it again", StoreWarning, stacklevel=3)


def manifest(arrays: Mapping[str, np.ndarray], described: Mapping[str, Any], type_name: str) -> dict:
    """What one records object stored: each array's shape and dtype, and a SHA-256 of its type, descriptions
    and arrays (:func:`content_sha256`), checked by :func:`read_records` before the records are used."""
    return {"arrays": {name: {"shape": list(a.shape), "dtype": a.dtype.str} for name, a in arrays.items()},
            "sha256": content_sha256(arrays, described, type_name)}


def content_sha256(arrays: Mapping[str, np.ndarray], described: Mapping[str, Any], type_name: str) -> str:
    """SHA-256 of a records object's type name, its descriptions (canonical JSON) and every array (name, dtype,
    shape, bytes), in name order."""
    digest = hashlib.sha256(json.dumps({"type": type_name, "fields": described}, sort_keys=True,
                                       ensure_ascii=False).encode())
    for name in sorted(arrays):
        data = np.ascontiguousarray(arrays[name])
        digest.update(f"\0{name}\0{data.dtype.str}\0{list(data.shape)}\0".encode() + data.tobytes())
    return digest.hexdigest()


def _checked_manifest(entry: Any, n_runs: int) -> tuple[dict[str, tuple[tuple[int, ...], np.dtype]], str]:
    """``({array: (shape, dtype)}, sha256)`` of a stored manifest; :class:`Damaged` when it is malformed, or an
    array's first (run) axis is not ``n_runs``, or the arrays would not fit in memory."""
    from amrls.utils.memory import require_memory

    if not isinstance(entry, dict) or "manifest" not in entry:
        raise Damaged("no manifest (written by an older amrls): it cannot be verified")
    found = entry["manifest"]
    if not (isinstance(found, dict) and isinstance(found.get("arrays"), dict) and found["arrays"]
            and isinstance(found.get("sha256"), str)):
        raise Damaged("malformed manifest")
    arrays, total = {}, 0
    for name, item in found["arrays"].items():
        shape = item.get("shape") if isinstance(item, dict) else None
        if not (isinstance(shape, list) and shape and all(type(n) is int and n >= 0 for n in shape)):
            raise Damaged(f"array {name}: malformed shape in the manifest")
        try:
            dtype = np.dtype(item.get("dtype"))
        except TypeError:
            raise Damaged(f"array {name}: unknown dtype {item.get('dtype')!r}") from None
        if dtype.kind not in "biuf":
            raise Damaged(f"array {name}: dtype {dtype} is not a number dtype")
        if shape[0] != n_runs:
            raise Damaged(f"array {name} holds {shape[0]} runs, not the {n_runs} of its run range")
        arrays[name] = (tuple(shape), dtype)
        total += int(np.prod(shape, dtype=object)) * dtype.itemsize
    require_memory(total, "a stored records object")
    return arrays, found["sha256"]


def read_json_member(archive: zipfile.ZipFile, key: str) -> str:
    """The string of a 0-d text member ``KEY.npy`` (a chunk's ``meta``, a study's ``digest``), its header first."""
    from amrls.saved import npy_headers

    shape, dtype = npy_headers(archive, [key])[key]
    if shape != () or dtype.kind != "U" or dtype.itemsize > 4 * MAX_META_CHARS:
        raise Damaged(f"member {key} is not a short text ({shape}, {dtype})")
    with archive.open(f"{key}.npy") as member:
        return str(np.lib.format.read_array(member, allow_pickle=False))


def read_records(archive: zipfile.ZipFile, prefix: str, entry: Any, *, first_run: int, n_runs: int):
    """The records object stored under ``prefix`` in ``archive``, as ``entry`` (``type``, ``fields``,
    ``manifest``) describes it, runs ``first_run ..`` ``first_run + n_runs − 1``.

    Every array's npy header must declare its manifest's shape and dtype before it is decompressed
    (:func:`amrls.saved.npy_headers`); the arrays' SHA-256 must match; counts (:data:`NON_NEGATIVE`) are
    ≥ 0 and ``run_index`` is the run range. Anything else is :class:`Damaged`.
    """
    from amrls.saved import npy_headers

    expected, sha = _checked_manifest(entry, n_runs)
    type_name, described = entry.get("type"), entry.get("fields")
    if not isinstance(type_name, str) or not isinstance(described, dict):
        raise Damaged("malformed type or fields")
    headers = npy_headers(archive, [prefix + name for name in expected])
    for name, (shape, dtype) in expected.items():
        if headers[prefix + name] != (shape, dtype):
            found_shape, found_dtype = headers[prefix + name]
            raise Damaged(f"array {name} is {found_shape} {found_dtype}, its manifest says {shape} {dtype}")
    arrays = {}
    for name in expected:
        with archive.open(f"{prefix}{name}.npy") as member:
            arrays[name] = np.lib.format.read_array(member, allow_pickle=False)
    if content_sha256(arrays, described, type_name) != sha:
        raise Damaged("its arrays or descriptions do not match their SHA-256 (edited or damaged)")
    for name in NON_NEGATIVE & set(arrays):
        if (arrays[name] < 0).any():
            raise Damaged(f"array {name} holds a negative count")
    if "run_index" in arrays and not np.array_equal(arrays["run_index"], np.arange(first_run, first_run + n_runs)):
        raise Damaged(f"its run_index is not runs {first_run}..{first_run + n_runs - 1}")
    values = dict(arrays)
    values.update({name: tuple(v) if isinstance(v, list) else v for name, v in described.items()})
    records = records_class(type_name)(**values)
    again, again_described = split_records(records)  # every field of the type, of the types it had when stored
    if set(again) != set(arrays) or again_described != described:
        raise Damaged(f"its arrays and fields are not those of {type_name}")
    return records


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """SHA-256 of every ``.py`` and data file of the ``amrls`` package, with the package, NumPy and numba versions."""
    import numba

    import amrls
    from amrls.utils.jit import PACKAGE_DIR

    digest = hashlib.sha256(f"amrls {amrls.__version__} numpy {np.__version__} numba {numba.__version__}".encode())
    for path in sorted(PACKAGE_DIR.rglob("*")):
        if path.suffix in (".py", ".txt") and "__pycache__" not in path.parts:
            digest.update(path.relative_to(PACKAGE_DIR).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def describe(obj) -> Any:
    """A JSON-able description of ``obj`` that is equal for equal settings, in every process.

    Numbers, strings and ``None`` stand for themselves; sequences and mappings
    item by item; a NumPy array by dtype, shape and SHA-256 of its bytes;
    a dataclass by its type and fields; a function by its module and name (its
    code is in :func:`code_fingerprint`); ``functools.partial`` by its function
    and bound arguments. Anything else whose ``repr`` names a memory address is
    :class:`Unstorable`: it has no stable description.
    """
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else repr(obj)
    if isinstance(obj, np.generic):
        return describe(obj.item())
    if isinstance(obj, np.ndarray):
        data = np.ascontiguousarray(obj)
        if data.dtype.hasobject:
            raise Unstorable("an object array has no stable description")
        return {"array": data.dtype.str, "shape": list(data.shape), "sha256": hashlib.sha256(data.tobytes()).hexdigest()}
    if isinstance(obj, enum.Enum):
        return f"{type(obj).__qualname__}.{obj.name}"
    if isinstance(obj, functools.partial):
        return {"call": describe(obj.func), "args": describe(obj.args), "kwargs": describe(obj.keywords)}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"type": qualified_name(type(obj)),
                "fields": {f.name: describe(getattr(obj, f.name)) for f in dataclasses.fields(obj)}}
    if isinstance(obj, Mapping):
        return {str(k): describe(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, (tuple, list)):
        return [describe(v) for v in obj]
    if isinstance(obj, (set, frozenset)):
        return sorted((describe(v) for v in obj), key=repr)
    function = getattr(obj, "py_func", obj)  # a numba dispatcher: the Python function it compiles
    if callable(function) and hasattr(function, "__qualname__"):
        return f"{getattr(function, '__module__', '?')}.{function.__qualname__}"
    text = repr(obj)
    if " at 0x" in text:
        raise Unstorable(f"{type(obj).__name__} has no stable description: {text}")
    return f"{qualified_name(type(obj))}({text})"


def qualified_name(kind: type) -> str:
    """``module:qualname`` of a type: how a stored record names its class (:func:`records_class` reads it back)."""
    return f"{kind.__module__}:{kind.__qualname__}"


def study_key(study: str, conditions: Mapping[str, Any], *, runs: int, seed: int) -> dict:
    """The cache key of ``runs`` runs of ``conditions`` (label → run batch) of study ``study`` under ``seed``."""
    key = {"format": FORMAT, "study": study, "runs": int(runs), "seed": int(seed), "code": code_fingerprint(),
           "conditions": {label: describe(batch) for label, batch in conditions.items()}}
    key["digest"] = hashlib.sha256(json.dumps(key, sort_keys=True, ensure_ascii=False).encode()).hexdigest()
    return key


def study_dir(out: Path, study: str) -> Path:
    """Where study ``study``'s files live under ``out``."""
    return Path(out) / STUDIES_DIR / study


def atomic_write(path: Path, write: Callable[[Any], None], mode: str = "w") -> Path:
    """Call ``write(handle)`` on a temporary file beside ``path``, then move it onto ``path`` in one step."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with temporary.open(mode, **({"newline": ""} if "b" not in mode else {})) as handle:
            write(handle)
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()
    return path


def atomic_write_text(path: Path, text: str) -> Path:
    """``path.write_text(text)``, atomically (:func:`atomic_write`)."""
    return atomic_write(path, lambda handle: handle.write(text))


EPISODE_COLUMNS = ("condition", "run", "episode", "steps", "return", "success")
"""The columns of ``episodes.csv``: one row per condition, run and episode (``docs/outputs.md``)."""
RUN_COLUMNS = ("condition", "run", "cpu_seconds")
"""The columns of ``runs.csv``: one row per condition and run; ``cpu_seconds`` is the CPU time of the whole run."""


def write_episode_rows(handle, study: str | None, results: Mapping[str, Any], *, header: bool = True) -> None:
    """``episodes.csv`` (:data:`EPISODE_COLUMNS`; the header first unless ``header`` is false) of one study's
    ``{condition: records}``; with ``study`` given, a first column ``study`` holds it (for files that mix
    studies). Records without ``episode_rows`` (no per-episode data) give no rows.

    A records type's ``episode_rows()`` yields ``(run, episode, steps, return, success, cpu_seconds)``; the
    run's CPU time goes to ``runs.csv`` instead (:func:`write_run_rows`), once per run.
    """
    writer = csv.writer(handle)
    lead = [] if study is None else [study]
    if header:
        writer.writerow((["study"] if study is not None else []) + list(EPISODE_COLUMNS))
    for condition, records in results.items():
        for row in getattr(records, "episode_rows", lambda: ())():
            writer.writerow([*lead, condition, *row[:5]])


def write_run_rows(handle, results: Mapping[str, Any]) -> None:
    """``runs.csv`` (:data:`RUN_COLUMNS`) of one study's ``{condition: records}``: each run's CPU seconds."""
    writer = csv.writer(handle)
    writer.writerow(RUN_COLUMNS)
    for condition, records in results.items():
        cpu = getattr(records, "cpu_seconds", None)
        if cpu is not None:
            for run, seconds in zip(records.run_index, cpu):
                writer.writerow([condition, int(run), round(float(seconds), 6)])


def split_records(records) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """A records dataclass's arrays and its JSON-able descriptions; fields that default to ``None`` are dropped
    (they describe one batch's memory, :mod:`amrls.runner.records`). :class:`Unstorable` for anything else;
    a study (:func:`save_study`) and a chunk (:meth:`amrls.experiments.chunks.ChunkStore.save`) store these."""
    if not dataclasses.is_dataclass(records) or isinstance(records, type):
        raise Unstorable(f"records of type {type(records).__name__} are not a dataclass")
    arrays, described = {}, {}
    for f in dataclasses.fields(records):
        value = getattr(records, f.name)
        if isinstance(value, np.ndarray):
            if value.dtype.hasobject:
                raise Unstorable(f"field {f.name!r} is an object array")
            arrays[f.name] = value
        elif f.default is None:
            continue
        elif value is None or isinstance(value, (bool, int, float, str)) or (
                isinstance(value, tuple) and all(isinstance(v, (bool, int, float, str)) for v in value)):
            described[f.name] = list(value) if isinstance(value, tuple) else value
        else:
            raise Unstorable(f"field {f.name!r} of {type(records).__name__} ({type(value).__name__}) cannot be stored")
    return arrays, described


def save_study(out: Path, key: dict, results: Mapping[str, Any]) -> Path:
    """Write one finished study's ``{condition: records}`` under ``out/studies/KEY/`` atomically; its folder.

    Raises :class:`Unstorable` (before writing anything) when a record cannot be stored.
    """
    folder = study_dir(out, key["study"])
    arrays, conditions = {}, []
    for k, (label, records) in enumerate(results.items()):
        fields, described = split_records(records)
        arrays.update({f"{k}/{name}": value for name, value in fields.items()})
        type_name = qualified_name(type(records))
        conditions.append({"label": label, "type": type_name, "arrays": list(fields), "fields": described,
                           "manifest": manifest(fields, described, type_name)})
    arrays["digest"] = np.array(key["digest"])
    atomic_write(folder / "records.npz", lambda handle: np.savez_compressed(handle, **arrays), mode="wb")
    write_tables(folder, results)
    document = {"key": key, "conditions": conditions}
    atomic_write_text(folder / "study.json", json.dumps(document, indent=1, ensure_ascii=False) + "\n")
    return folder


def load_study(out: Path, key: dict) -> dict[str, Any] | None:
    """The stored ``{condition: records}`` of the study of ``key``, or ``None`` when there is none stored under
    exactly this key (missing or stale: silently), or its files are damaged, edited or unverifiable (then with
    one :class:`StoreWarning` line naming the file: :func:`read_records` says what is checked)."""
    folder = study_dir(out, key["study"])
    path = folder / "study.json"
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:  # json.JSONDecodeError and UnicodeDecodeError are ValueErrors
        refuse(path, f"unreadable ({type(exc).__name__}: {exc})")
        return None
    stored_key = document.get("key") if isinstance(document, dict) else None
    if not isinstance(stored_key, dict) or not isinstance(document.get("conditions"), list):
        refuse(path, "not a study document (an object with a key and a list of conditions expected)")
        return None
    if stored_key.get("digest") != key["digest"] or stored_key != key:
        return None  # another study's arguments or code: stale, replaced when this one is stored
    path = folder / "records.npz"
    try:
        labels = [entry.get("label") if isinstance(entry, dict) else None for entry in document["conditions"]]
        if labels != list(key["conditions"]):
            raise Damaged(f"study.json lists conditions {labels}, its key {list(key['conditions'])}")
        with zipfile.ZipFile(path) as archive:
            if read_json_member(archive, "digest") != key["digest"]:
                raise Damaged("written by another run than its study.json")
            results = {label: read_records(archive, f"{k}/", entry, first_run=0, n_runs=key["runs"])
                       for k, (label, entry) in enumerate(zip(labels, document["conditions"]))}
    except Exception as exc:  # noqa: BLE001 - a damaged file raises anything (BadZipFile, EOFError, zlib.error, ...)
        refuse(path, str(exc) if isinstance(exc, Damaged) else f"unreadable ({type(exc).__name__}: {exc})")
        return None
    if not all((folder / name).is_file() for name in TABLES):
        write_tables(folder, results)
    return results


TABLES = ("episodes.csv", "runs.csv")
"""The tidy tables of a study, written beside its records and linked from each experiment that reads it."""


def write_tables(folder: Path, results: Mapping[str, Any]) -> None:
    """``episodes.csv`` and ``runs.csv`` of one study's ``{condition: records}`` into ``folder``, atomically."""
    atomic_write(folder / "episodes.csv", lambda handle: write_episode_rows(handle, None, results))
    atomic_write(folder / "runs.csv", lambda handle: write_run_rows(handle, results))


def records_class(name: str) -> type:
    """The records dataclass named ``module:qualname``; only the package's own types are loaded."""
    module, _, qualname = name.partition(":")
    if not (module == "amrls" or module.startswith("amrls.")):
        raise ValueError(f"records type {name} is not one of amrls")
    kind = importlib.import_module(module)
    for part in qualname.split("."):
        kind = getattr(kind, part)
    if not dataclasses.is_dataclass(kind):
        raise ValueError(f"{name} is not a dataclass")
    return kind


def link_file(target: Path, link: Path) -> Path:
    """Make ``link`` hold ``target``'s content: a hard link (no copy on disk), else a copy.

    Not a symbolic link: a study's files are replaced (``os.replace``, a new
    file) when it is run again with other arguments, and a symbolic link would
    then show the new run's table under the old run's report. A hard link keeps
    the content it was made with.
    """
    link = Path(link)
    if link.is_symlink() or link.exists():
        link.unlink()
    try:
        os.link(target, link)
    except OSError:
        shutil.copyfile(target, link)
    return link
