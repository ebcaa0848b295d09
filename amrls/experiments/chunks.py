"""Chunks of runs: the unit that is computed, stored as it lands, resumed after a kill, and sent to a cluster.

A *chunk* is runs ``first_run .. first_run + n_runs − 1`` of one condition of a
study, evaluated with the condition's stream (:func:`condition_stream`; :mod:`amrls.experiments.base`,
"Random streams", says why it is one).
Run ``r`` draws from children of ``SeedSequence([seed, stream])`` that belong
to run ``r`` alone, so a chunk's records are those runs' rows of the records of
one call with every run, bit for bit, however the runs are chunked and
wherever each chunk is computed (``tests/test_chunks.py`` checks it for every
runner: maze, control, pursuit, GARL). Only ``cpu_seconds`` differs between
two computations: it is a measurement, not a result.

Backends
--------
:class:`LocalBackend` evaluates the chunks one after the other in this process
(each on ``jobs`` threads: the compiled loop over ``prange``).
:class:`RayBackend` submits each chunk as a Ray task (Ray is the optional extra
``amrls[ray]``) and yields the chunks as they complete. Without an address it
starts a local Ray instance; with ``address`` (``auto`` or ``HOST:PORT``) it
joins a running cluster. A worker process that dies mid-chunk gets its chunk
run again by Ray (``max_retries``): the records do not change, because the
chunk is a pure function of its arguments. A chunk that raises (a bug, a
NaN refused by a runner) is not retried: the study stops with one line naming
the condition and the first failing run.

Each worker compiles the kernels through numba's on-disk cache of the node's
installation (the package's ``__pycache__``, or the per-user fallback of
:mod:`amrls.utils.numba_cache`), so a node compiles once and every later worker
process on it loads the machine code. The first chunk runs alone before the
others are submitted, so that on a local instance one process compiles and the
rest load the cache instead of every worker compiling at once.

The chunk store
---------------
With a study's folder given (``out/studies/KEY/``, :mod:`amrls.experiments.store`),
every chunk is written to ``chunks/`` atomically as it completes — on either
backend — and a later call with the same arguments loads the chunks that are
there and computes only the missing ones. ``chunks/key.json`` holds the study's
cache key (:func:`~amrls.experiments.store.study_key`: runs, seed, the
conditions' description and the code fingerprint); a chunk folder written
under another key is refused with one line, never mixed in. Each chunk carries a
manifest (its key, run range, arrays' shapes and dtypes, SHA-256: :meth:`ChunkStore.load`);
one that disagrees with it or cannot be read is computed again, with one warning
line naming the file. Once the study is complete and stored, its chunk folder is deleted.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping

import numpy as np

from amrls.experiments.store import (Damaged, Unstorable, atomic_write, atomic_write_text, code_fingerprint, manifest,
                                     qualified_name, read_json_member, read_records, refuse, split_records)
from amrls.runner.records import concatenate_records
from amrls.runner.threads import resolve_threads
from amrls.utils.extras import check_available, require

CHUNKS_DIR = "chunks"
"""The folder of a study's finished chunks, under ``out/studies/KEY/``."""
KEY_FILE = "key.json"
RAY_MAX_RETRIES = 3
"""How many times Ray reruns a chunk whose worker process died (not one that raised)."""
RUN_CHUNK = 10
"""Runs per call of a condition's batch, the granularity of progress reports: the default chunk, which on
this process (the local backend) grows to the threads it runs on (:func:`default_chunk`)."""


def condition_stream(study: str, label: str) -> int:
    """The random stream of condition ``label`` of study ``study`` (:mod:`amrls.experiments.base`, "Random streams").

    A stable hash (not Python's ``hash``, which is salted per process), so the
    stream is the same in every process and on every machine.
    """
    digest = hashlib.blake2b(f"{study}\0{label}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little")


class ChunkFailed(ValueError):
    """A chunk raised: the message names the study, the condition and the first run that fails."""


@dataclass(frozen=True)
class Chunk:
    """Runs ``first_run .. first_run + n_runs − 1`` of condition ``label`` of ``study`` (module docstring)."""

    study: str
    label: str
    stream: int
    first_run: int
    n_runs: int

    @property
    def runs_text(self) -> str:
        last = self.first_run + self.n_runs - 1
        return f"run {self.first_run}" if self.n_runs == 1 else f"runs {self.first_run}-{last}"


def plan_chunks(study: str, labels: Iterable[str], runs: int, chunk: int) -> list[Chunk]:
    """Every chunk of ``runs`` runs of each condition, ``chunk`` runs at a time, condition by condition."""
    if runs < 1 or chunk < 1:
        raise ValueError(f"runs and chunk must be ≥ 1, got {runs} and {chunk}")
    return [Chunk(study, label, condition_stream(study, label), first, min(chunk, runs - first))
            for label in labels for first in range(0, runs, chunk)]


def evaluate_chunk(chunk: Chunk, batch: Callable, seed: int, jobs: int | None) -> Any:
    """The records of ``chunk``: ``batch(runs=n_runs, seed, stream, first_run, jobs)``.

    When the batch raises, the chunk's runs are tried one at a time to name the
    first one that fails (each run alone gives the same result as within the
    chunk); :class:`ChunkFailed` then carries the study, condition, run and cause.
    """
    try:
        return batch(runs=chunk.n_runs, seed=seed, stream=chunk.stream, first_run=chunk.first_run, jobs=jobs)
    except MemoryError:
        raise
    except Exception as exc:  # noqa: BLE001 - any failure of a runner is reported as one line
        failing, cause = chunk.first_run, exc
        if chunk.n_runs > 1:
            for run in range(chunk.first_run, chunk.first_run + chunk.n_runs):
                try:
                    batch(runs=1, seed=seed, stream=chunk.stream, first_run=run, jobs=jobs)
                except Exception as single:  # noqa: BLE001
                    failing, cause = run, single
                    break
        text = " ".join(f"{type(cause).__name__}: {cause}".split())
        raise ChunkFailed(f"study {chunk.study}, condition {chunk.label!r}, run {failing} failed: {text}") from None


def _evaluate_remote(chunk: Chunk, batch: Callable, seed: int, jobs: int | None) -> tuple[Any, str]:
    """:func:`evaluate_chunk` in a Ray worker, with the worker's code fingerprint (checked by the driver)."""
    return evaluate_chunk(chunk, batch, seed, jobs), code_fingerprint()


# --------------------------------------------------------------------------- backends


class LocalBackend:
    """Every chunk in this process, in order, each on ``jobs`` threads (the embedded default)."""

    name = "local"

    def run(self, chunks: list[Chunk], batches: Mapping[str, Callable], seed: int, jobs: int | None
            ) -> Iterator[tuple[Chunk, Any]]:
        for chunk in chunks:
            yield chunk, evaluate_chunk(chunk, batches[chunk.label], seed, jobs)


def _import_ray():
    return require("ray", "the ray backend")


RAY_CONNECT_SECONDS = 20.0
"""How long joining a cluster (``--address``) may take before it is given up: a reachable port that is
not a Ray head would otherwise keep Ray retrying for minutes."""
RAY_PROBE_SECONDS = 5.0
"""How long resolving the head's host name, and opening a TCP connection to its port, may each take."""


def parse_address(address: str) -> tuple[str, int] | None:
    """``(host, port)`` of a ``HOST:PORT`` (or ``ray://HOST:PORT``) cluster address, ``None`` for ``auto``;
    one ``ValueError`` line for any other form or a port outside 1..65535."""
    if address == "auto":
        return None
    text = address[len("ray://"):] if address.startswith("ray://") else address
    host, sep, port = text.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host  # [IPv6]:PORT
    if not sep or not host or not port.isdigit() or not 1 <= int(port) <= 65535 or any(c.isspace() for c in text):
        raise ValueError(f"--address {address!r} is not auto nor HOST:PORT with a port in 1..65535 "
                         "(e.g. 10.0.0.5:6379, the head's `ray start --head --port 6379`)")
    return host, int(port)


def _within(seconds: float, call: Callable[[], Any]) -> tuple[bool, Any]:
    """``(True, call())``, or ``(False, None)`` when it has not returned in ``seconds`` (it is left to end in a
    daemon thread, which does not keep the process alive); an exception of ``call`` is raised here."""
    import threading

    box: dict[str, Any] = {}

    def target():
        try:
            box["value"] = call()
        except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
            box["error"] = exc

    thread = threading.Thread(target=target, name="amrls-ray-connect", daemon=True)
    thread.start()
    thread.join(seconds)
    if thread.is_alive():
        return False, None
    if "error" in box:
        raise box["error"]
    return True, box.get("value")


def check_reachable(address: str) -> None:
    """Refuse, in one line, a ``HOST:PORT`` whose host does not resolve or whose port takes no TCP connection
    (each within :data:`RAY_PROBE_SECONDS`): Ray itself would retry such an address for minutes."""
    import socket

    parsed = parse_address(address)
    if parsed is None:
        return
    host, port = parsed
    fix = (f"start a cluster there with `ray start --head --port {port}` (docs/cluster.md), or leave out "
           "--address to start a local Ray instance")
    try:
        done, found = _within(RAY_PROBE_SECONDS, lambda: socket.getaddrinfo(host, port, type=socket.SOCK_STREAM))
    except (OSError, UnicodeError) as exc:
        raise ValueError(f"cannot join Ray at {address}: host {host!r} does not resolve ({exc}); {fix}") from None
    if not done:
        raise ValueError(f"cannot join Ray at {address}: host {host!r} did not resolve in {RAY_PROBE_SECONDS:g} s; "
                         f"{fix}")
    errors = []
    for family, kind, proto, _, where in found:
        try:
            with socket.socket(family, kind, proto) as probe:
                probe.settimeout(RAY_PROBE_SECONDS)
                probe.connect(where)
            return
        except OSError as exc:
            errors.append(exc.strerror or type(exc).__name__)
    raise ValueError(f"cannot join Ray at {address}: nothing answers on port {port} "
                     f"({', '.join(dict.fromkeys(errors))}); {fix}")


def _not_main_thread(record) -> bool:
    """A logging filter: drop Ray's notice that ``ray.init`` in a thread sets no SIGTERM handler (amrls handles
    the driver's Ctrl-C itself, and the notice would be a stray line on every ``--address`` run)."""
    return not record.getMessage().startswith("SIGTERM handler is not set")


class RayBackend:
    """Each chunk as a Ray task; chunks are yielded as they complete (module docstring, "Backends").

    ``address`` is ``None`` (start a local instance, unless this process is
    already connected to one), ``"auto"`` (the cluster this machine belongs
    to) or ``"HOST:PORT"`` (a head node). Each task reserves ``cpus`` CPUs and
    runs its chunk on that many threads, so workers do not oversubscribe a node.
    A malformed address is refused here, an unreachable one by :meth:`connect`
    within :data:`RAY_CONNECT_SECONDS`.
    """

    name = "ray"

    def __init__(self, address: str | None = None, *, cpus: int = 1, init_options: Mapping[str, Any] | None = None):
        if cpus < 1:
            raise ValueError(f"cpus per task must be ≥ 1, got {cpus}")
        if address is not None:
            parse_address(address)
        self.address, self.cpus, self.init_options = address, cpus, dict(init_options or {})
        self._remote = None

    def connect(self):
        """Connect to (or start) Ray once; the ``ray`` module.

        Joining a cluster (``address`` given) first checks that its host resolves and its port answers
        (:func:`check_reachable`), then gives ``ray.init`` :data:`RAY_CONNECT_SECONDS`; past that the
        attempt is abandoned with one line (its thread is a daemon: no Ray process outlives the command).
        """
        import logging

        ray = _import_ray()
        if not ray.is_initialized():
            options = {"include_dashboard": False, "logging_level": logging.WARNING, "log_to_driver": False,
                       **self.init_options}
            where = self.address or "a local instance"
            fix = "start a cluster with `ray start --head` (docs/cluster.md), or leave out --address"
            try:
                if self.address is None:
                    ray.init(**options)
                else:
                    check_reachable(self.address)
                    worker_log = logging.getLogger("ray._private.worker")
                    worker_log.addFilter(_not_main_thread)
                    try:
                        done, _ = _within(RAY_CONNECT_SECONDS, lambda: ray.init(address=self.address, **options))
                    finally:
                        worker_log.removeFilter(_not_main_thread)
                    if not done:
                        raise ValueError(f"cannot join Ray at {where}: no Ray head answered within "
                                         f"{RAY_CONNECT_SECONDS:g} s; {fix}")
            except (ConnectionError, RuntimeError) as exc:
                raise ValueError(f"cannot start or join Ray at {where}: {' '.join(str(exc).split())}"
                                 + ("" if self.address is None else f"; {fix}")) from None
        if self._remote is None:
            self._remote = ray.remote(num_cpus=self.cpus, max_retries=RAY_MAX_RETRIES,
                                      retry_exceptions=False)(_evaluate_remote)
        return ray

    def run(self, chunks: list[Chunk], batches: Mapping[str, Callable], seed: int, jobs: int | None
            ) -> Iterator[tuple[Chunk, Any]]:
        if not chunks:
            return
        ray = self.connect()
        refs = {label: ray.put(batch) for label, batch in batches.items()}  # each condition sent once, not per chunk
        fingerprint = code_fingerprint()

        def submit(chunk):
            return self._remote.remote(chunk, refs[chunk.label], seed, self.cpus)

        # The first chunk alone warms numba's cache of its node (module docstring), then all the others.
        pending = {submit(chunks[0]): chunks[0]}
        rest = iter(chunks[1:])
        first = True
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                ref = done[0]
                chunk = pending.pop(ref)
                records, theirs = self._get(ray, ref, chunk)
                if theirs != fingerprint:
                    raise ValueError(f"a Ray worker runs other amrls code (fingerprint {theirs[:12]}) than this "
                                     f"driver ({fingerprint[:12]}); install the same amrls on every node")
                if first:
                    pending.update({submit(c): c for c in rest})
                    first = False
                yield chunk, records
        finally:
            for ref in pending:  # stopped early (an error, Ctrl-C): no orphan work left on the cluster
                ray.cancel(ref, force=True)

    @staticmethod
    def _get(ray, ref, chunk: Chunk):
        from ray import exceptions

        try:
            return ray.get(ref)
        except exceptions.RayTaskError as exc:
            cause = exc.cause if isinstance(getattr(exc, "cause", None), BaseException) else exc
            if isinstance(cause, ChunkFailed):
                raise ChunkFailed(str(cause)) from None
            raise ChunkFailed(f"study {chunk.study}, condition {chunk.label!r}, {chunk.runs_text} failed: "
                              f"{' '.join(str(cause).split())[:500]}") from None
        except (exceptions.WorkerCrashedError, exceptions.NodeDiedError, exceptions.ObjectLostError) as exc:
            raise ChunkFailed(f"study {chunk.study}, condition {chunk.label!r}, {chunk.runs_text}: the worker died "
                              f"{RAY_MAX_RETRIES + 1} times ({type(exc).__name__})") from None


def make_backend(backend: str | LocalBackend | RayBackend | None, address: str | None = None, jobs: int | None = None):
    """A backend from its name (``local``, ``ray``) or as given; ``address`` only with ``ray``."""
    if backend is None or backend == "local":
        if address is not None:
            raise ValueError("--address needs --backend ray")
        return LocalBackend()
    if backend == "ray":
        check_available(("ray",), "--backend ray")  # now, not when the first chunk is sent
        return RayBackend(address, cpus=jobs or 1)
    if isinstance(backend, (LocalBackend, RayBackend)):
        return backend
    raise ValueError(f"unknown backend {backend!r}; choose local or ray")


# --------------------------------------------------------------------------- the chunk store


class ChunkStore:
    """A study's finished chunks under ``folder`` (``out/studies/KEY/chunks``), for the study's cache ``key``.

    Opening refuses a folder written under another key (:class:`ValueError`,
    one line); ``fresh`` discards it instead. Each chunk carries its own
    manifest (:meth:`load` says what is checked), so an unreadable ``key.json``
    is replaced, with one warning, and its chunks are checked one by one.
    """

    def __init__(self, folder: Path, key: dict, *, fresh: bool = False):
        self.folder, self.key = Path(folder), key
        if fresh:
            shutil.rmtree(self.folder, ignore_errors=True)
        stored = self._stored_key()
        self._keyed = stored is not None  # the folder is made with the first chunk: a failed start leaves nothing
        if stored is not None and stored != key:
            raise ValueError(f"{self.folder} holds chunks of {self._differs(stored)} than this command's; "
                             "resume with the same code and arguments, or delete that folder (or pass --fresh) "
                             "to start the study over")

    def _stored_key(self) -> dict | None:
        path = self.folder / KEY_FILE
        try:
            stored = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None
        except (OSError, ValueError) as exc:  # damaged: rewritten with the first chunk saved
            refuse(path, f"unreadable ({type(exc).__name__})")
            return None
        if not isinstance(stored, dict):
            refuse(path, "not a key (a JSON object expected)")
            return None
        return stored

    def _differs(self, stored: dict) -> str:
        what = [name for name in ("runs", "seed") if stored.get(name) != self.key.get(name)]
        if stored.get("code") != self.key.get("code"):
            what.append("another code version")
        if stored.get("conditions") != self.key.get("conditions"):
            what.append("other conditions")
        if not what:
            return "another key"
        return "other " + ", ".join(what) if what[0] in ("runs", "seed") else ", ".join(what)

    def path(self, chunk: Chunk) -> Path:
        return self.folder / f"{chunk.stream:016x}-{chunk.first_run}-{chunk.n_runs}.npz"

    def save(self, chunk: Chunk, records) -> Path:
        """Write one chunk's records atomically: arrays in the npz, and as a JSON string in it (``meta``) the
        study's key digest and code, the chunk's condition and run range, the records' type and descriptions,
        and the manifest (arrays' shapes and dtypes, SHA-256: :func:`~amrls.experiments.store.manifest`)."""
        arrays, described = split_records(records)
        if not self._keyed:
            atomic_write_text(self.folder / KEY_FILE, json.dumps(self.key, indent=1, ensure_ascii=False) + "\n")
            self._keyed = True
        type_name = qualified_name(type(records))
        meta = {"digest": self.key["digest"], "code": self.key["code"], "label": chunk.label, "type": type_name,
                "fields": described, "first_run": chunk.first_run, "n_runs": chunk.n_runs,
                "manifest": manifest(arrays, described, type_name)}
        payload = {f"a/{name}": value for name, value in arrays.items()}
        payload["meta"] = np.array(json.dumps(meta, ensure_ascii=False))
        return atomic_write(self.path(chunk), lambda handle: np.savez_compressed(handle, **payload), mode="wb")

    def load(self, chunk: Chunk):
        """The stored records of ``chunk``, or ``None``: not there (silently), or not to be trusted (one
        :class:`~amrls.experiments.store.StoreWarning` line naming the file). Either way it is computed again.

        Trusted means: a readable npz whose ``meta`` names this study's key and code, this condition and the
        run range of the file's name; whose every array's npy header declares the manifest's shape (first axis:
        the chunk's runs) and dtype before it is decompressed; whose arrays match the manifest's SHA-256;
        whose counts are ≥ 0 and whose ``run_index`` is the run range
        (:func:`~amrls.experiments.store.read_records`).
        """
        path = self.path(chunk)
        try:
            with zipfile.ZipFile(path) as archive:
                meta = json.loads(read_json_member(archive, "meta"))
                if not isinstance(meta, dict):
                    raise Damaged("its meta is not a JSON object")
                if meta.get("code", self.key["code"]) != self.key["code"]:
                    raise Damaged("written by another code version")
                if meta.get("digest") != self.key["digest"]:
                    raise Damaged("written under another study key")
                if (meta.get("label"), meta.get("first_run"), meta.get("n_runs")) != (
                        chunk.label, chunk.first_run, chunk.n_runs):
                    raise Damaged(f"it holds condition {meta.get('label')!r}, first run {meta.get('first_run')!r}, "
                                  f"{meta.get('n_runs')!r} runs, not those of its name")
                return read_records(archive, "a/", meta, first_run=chunk.first_run, n_runs=chunk.n_runs)
        except FileNotFoundError:
            return None
        except Exception as exc:  # noqa: BLE001 - a damaged file raises anything (BadZipFile, EOFError, zlib.error ...)
            refuse(path, str(exc) if isinstance(exc, Damaged) else f"unreadable ({type(exc).__name__}: {exc})")
            return None

    def remove(self) -> None:
        """Delete the folder (the study is complete and stored whole)."""
        shutil.rmtree(self.folder, ignore_errors=True)


# --------------------------------------------------------------------------- running a study's chunks


@dataclass
class ChunkReport:
    """What one chunked run of a study did: chunks in all, loaded from the store, computed."""

    total: int = 0
    resumed: int = 0
    computed: int = 0
    seconds: float = 0.0


def default_chunk(backend, jobs: int | None) -> int:
    """Runs per chunk when none is asked for: :data:`RUN_CHUNK`, or on the local
    backend at least the threads a chunk runs on (``jobs``, default every core numba has), since a compiled
    loop spreads one chunk's runs over its threads: chunks of 10 would leave the cores past the tenth idle.
    A Ray cluster spreads chunks over its workers instead. The records do not depend on the chunk."""
    if isinstance(backend, LocalBackend):
        return max(RUN_CHUNK, resolve_threads(jobs))
    return RUN_CHUNK


def run_chunks(study: str, conditions: Mapping[str, Callable], *, runs: int, seed: int, jobs: int | None,
               chunk: int | None = None, backend=None, store: ChunkStore | None = None,
               progress: Callable[[int], None] | None = None, report: ChunkReport | None = None) -> dict[str, Any]:
    """``{label: records}`` of ``runs`` runs of every condition, computed chunk by chunk on ``backend``
    (``chunk`` runs each, default :func:`default_chunk`).

    Chunks already in ``store`` are loaded, the others computed and saved
    there as they complete; ``progress(n)`` is called for every chunk of ``n``
    runs (loaded or computed). The records equal :func:`~amrls.experiments.base.run_conditions`'s
    for any ``chunk``, ``jobs`` and backend.
    """
    backend = make_backend(backend)
    chunk = default_chunk(backend, jobs) if chunk is None else chunk
    report = report if report is not None else ChunkReport()
    started = time.perf_counter()
    plan = plan_chunks(study, conditions, runs, chunk)
    report.total = len(plan)
    parts: dict[Chunk, Any] = {}
    if store is not None:
        for c in plan:
            records = store.load(c)
            if records is not None:
                parts[c] = records
                report.resumed += 1
                if progress:
                    progress(c.n_runs)
    missing = [c for c in plan if c not in parts]
    for c, records in backend.run(missing, {c.label: conditions[c.label] for c in missing}, seed, jobs):
        if store is not None:
            try:
                store.save(c, records)
            except Unstorable:  # records the store cannot hold: the study still runs, unstored (store.py)
                store.remove()
                store = None
        parts[c] = records
        report.computed += 1
        if progress:
            progress(c.n_runs)
    report.seconds = time.perf_counter() - started
    return {label: concatenate_records([parts[c] for c in plan if c.label == label]) for label in conditions}


def chunk_store_for(study_folder: Path, key: dict, *, fresh: bool = False) -> ChunkStore:
    """The chunk store of the study stored in ``study_folder`` (``out/studies/KEY``)."""
    return ChunkStore(Path(study_folder) / CHUNKS_DIR, key, fresh=fresh)


__all__ = ["RUN_CHUNK", "Chunk", "ChunkFailed", "ChunkReport", "ChunkStore", "LocalBackend", "RayBackend",
           "chunk_store_for", "condition_stream", "default_chunk", "evaluate_chunk", "make_backend", "plan_chunks",
           "run_chunks"]
