"""numba's on-disk cache, made to survive what a user's machine does to it.

numba (``numba/core/caching.py``, 0.68) fails in four ways that have nothing
to do with the code being compiled:

* a corrupt cache file (a disk that filled up, a copy cut short) raises an
  unpickling error from deep inside on every later call, until someone
  deletes ``__pycache__``;
* a read-only install whose ``__pycache__`` holds a shipped cache is ignored
  (numba uses the in-tree folder only when it can write there) and every
  kernel is compiled again, ~25 s, in every process;
* with no writable place at all (read-only install, read-only home) numba
  refuses to define a cached function: ``cannot cache function ...: no
  locator available``, at import;
* saving an entry now and then raises ``ReferenceError: underlying object
  has vanished`` (github.com/numba/numba/issues/9348; seen for the GARL evaluator, whose
  compiled functions are arguments), which ended the user's run.

:func:`install` (called once from ``amrls/__init__.py``, before any kernel is
defined) mends all three for the functions of this package only: a corrupt
entry is deleted with a one-line warning and compiled afresh; a read-only
in-tree cache is read (and nothing written beside it); a folder under the
system's temporary directory is the last place tried; and an entry that
cannot be saved is skipped with a one-line warning. Failing to *write* the
cache is never an error: the cache is only a saving of time. Other packages'
functions keep numba's own behaviour.

These are numba internals, hence numba's upper bound in ``pyproject.toml``.
"""

from __future__ import annotations

import inspect
import os
import tempfile
import warnings
from pathlib import Path

from numba.core import caching

PACKAGE_DIR = Path(os.path.abspath(__file__)).parent.parent


NUMBA_9348 = "numba issue #9348, github.com/numba/numba/issues/9348"


class CacheWarning(UserWarning):
    """A cache entry of ``amrls`` was unusable and was compiled afresh."""


def _ours(cache) -> bool:
    try:
        return Path(os.path.abspath(inspect.getfile(cache._py_func))).is_relative_to(PACKAGE_DIR)
    except (TypeError, AttributeError):
        return False


def _discard_index(cache, warning: str) -> None:
    """Delete a cached function's index file (the data files it named are overwritten by the next save) and
    say so: ``warning`` with ``{name}`` for the function's name, as one :class:`CacheWarning`."""
    index = getattr(cache._cache_file, "_index_path", None)
    if index and os.path.exists(index):
        try:
            os.unlink(index)
        except OSError:
            pass
    name = getattr(cache._py_func, "__qualname__", cache._name)
    warnings.warn(warning.replace("{name}", name), CacheWarning, stacklevel=3)


def _load_or_discard(original):
    def load_overload(self, sig, target_context):
        try:
            return original(self, sig, target_context)
        except Exception as exc:  # unpickling garbage can raise anything  # noqa: BLE001
            if not _ours(self):
                raise
            _discard_index(self, "numba's cached code for {name} was unreadable "
                                 f"({type(exc).__name__}); compiling it again")
            return None
    return load_overload


def _save_or_skip(original):
    def save_overload(self, sig, data):
        try:
            original(self, sig, data)
        except OSError:
            if not _ours(self):
                raise
        except ReferenceError as exc:  # numba/numba#9348: a weak reference gone while pickling the index
            if not _ours(self):
                raise
            # Seen here only with an index that earlier processes had filled, and then in every later process
            # until the index was deleted (a fresh one saved fine): delete it, so that the next process starts one.
            _discard_index(self, f"numba could not save its compiled code for {{name}} ({exc}; {NUMBA_9348}); "
                                 "its cache index was removed and is rebuilt by the next run")
    return save_overload


class _PackageOnly:
    """A locator mixin that serves the functions of this package only (others keep numba's locators)."""

    @classmethod
    def from_function(cls, py_func, py_file):
        if not Path(os.path.abspath(py_file)).is_relative_to(PACKAGE_DIR):
            return None
        return super().from_function(py_func, py_file)


class ReadOnlyInTreeCacheLocator(_PackageOnly, caching.InTreeCacheLocator):
    """The package's own ``__pycache__`` when it cannot be written but holds a shipped cache: read it."""

    def ensure_cache_path(self):
        path = Path(self.get_cache_path())
        if not any(path.glob("*.nbi")):
            raise OSError(f"no numba cache in {path}")


class TemporaryCacheLocator(_PackageOnly, caching.UserWideCacheLocator):
    """Last resort: a per-user folder under the system's temporary directory."""

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        root = Path(tempfile.gettempdir(), f"amrls-numba-cache-{os.getuid() if hasattr(os, 'getuid') else 0}")
        self._cache_path = str(root / self.get_suitable_cache_subpath(py_file))


def install() -> None:
    """Patch numba's cache for this package's functions (idempotent; see the module docstring)."""
    if getattr(caching.Cache, "_amrls_installed", False):
        return
    caching.Cache.load_overload = _load_or_discard(caching.Cache.load_overload)
    caching.Cache.save_overload = _save_or_skip(caching.Cache.save_overload)
    classes = caching.CacheImpl._locator_classes
    classes.insert(classes.index(caching.InTreeCacheLocator) + 1, ReadOnlyInTreeCacheLocator)
    classes.append(TemporaryCacheLocator)
    caching.Cache._amrls_installed = True
