"""numba's on-disk cache, kept outside the package and made to survive what a user's machine does to it.

Where the kernels are kept. numba's default is the source folder's own
``__pycache__``; inside ``site-packages`` that broke the package: ``pip
uninstall`` (or the uninstall step of ``pip install -e .`` after ``pip install
.``) removes the files pip installed and leaves numba's, and the left-over
``amrls/**/__pycache__`` folders then shadow an editable install as a
namespace package (``No module named 'amrls.aggregation.registry'``). So the
kernels of this package go, in this order, to:

1. ``$NUMBA_CACHE_DIR`` when it is set (numba's own rule, for every package);
2. ``$NUMBA_CACHE_DIR`` read-only, when it cannot be written but holds a cache
   (a warm cache shipped in an image, docs/robustness.md);
3. the per-user cache folder (``platformdirs.user_cache_dir("amrls")``, e.g.
   ``~/.cache/amrls`` on Linux), in a subfolder keyed by the amrls and numba
   versions (:func:`user_cache_root`), so an upgrade never reads another
   version's machine code;
4. a per-user folder under the system's temporary directory, the last resort.

Never into the package. Other packages' functions keep numba's locators.

What numba (``numba/core/caching.py``, 0.68) does wrong that is mended here:

* a corrupt cache file (a disk that filled up, a copy cut short) raises an
  unpickling error from deep inside on every later call: the entry is deleted
  with a one-line warning and compiled afresh;
* with no writable place at all (read-only home) numba refuses to define a
  cached function (``cannot cache function ...: no locator available``, at
  import): the temporary folder above is tried last;
* saving an entry now and then raises ``ReferenceError: underlying object
  has vanished`` (numba/numba#9348 on GitHub; seen for the GARL
  evaluator, whose compiled functions are arguments), which ended the user's
  run: the entry is skipped with a one-line warning.

Failing to *write* the cache is never an error: the cache is only a saving of
time. :func:`install` is called once from ``amrls/__init__.py``, before any
kernel is defined. These are numba internals, hence numba's upper bound in
``pyproject.toml``.
"""

from __future__ import annotations

import functools
import inspect
import os
import tempfile
import warnings
from importlib import metadata
from pathlib import Path

import numba
import platformdirs
from numba.core import caching

PACKAGE_DIR = Path(os.path.abspath(__file__)).parent.parent


NUMBA_9348 = "numba bug #9348 in numba/numba on GitHub"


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


@functools.cache
def amrls_version() -> str:
    """The installed distribution's version ("unknown" when amrls runs from a source tree it was not installed from)."""
    try:
        return metadata.version("amrls")
    except metadata.PackageNotFoundError:
        return "unknown"


def user_cache_root() -> Path:
    """The per-user folder of amrls's kernels for this amrls and numba version (``amrls clear-cache`` empties it)."""
    return Path(platformdirs.user_cache_dir("amrls", appauthor=False),
                f"kernels-amrls-{amrls_version()}-numba-{numba.__version__}")


class ReadOnlyProvidedCacheLocator(_PackageOnly, caching.UserProvidedCacheLocator):
    """``$NUMBA_CACHE_DIR`` when it cannot be written but holds a cache (a shipped one): read it, write nothing."""

    def ensure_cache_path(self):
        path = Path(self.get_cache_path())
        if not any(path.glob("*.nbi")):
            raise OSError(f"no numba cache in {path}")


class UserCacheLocator(_PackageOnly, caching.UserWideCacheLocator):
    """The per-user cache folder of :func:`user_cache_root`."""

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        self._cache_path = str(user_cache_root() / self.get_suitable_cache_subpath(py_file))


class ForeignInTreeCacheLocator(caching.InTreeCacheLocator):
    """numba's in-tree ``__pycache__`` locator for every package but this one (whose kernels never go there)."""

    @classmethod
    def from_function(cls, py_func, py_file):
        if Path(os.path.abspath(py_file)).is_relative_to(PACKAGE_DIR):
            return None
        return super().from_function(py_func, py_file)


class TemporaryCacheLocator(_PackageOnly, caching.UserWideCacheLocator):
    """Last resort: a per-user folder under the system's temporary directory."""

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        self._cache_path = str(_temporary_root() / self.get_suitable_cache_subpath(py_file))


def _temporary_root() -> Path:
    return Path(tempfile.gettempdir(), f"amrls-numba-cache-{os.getuid() if hasattr(os, 'getuid') else 0}")


def install() -> None:
    """Patch numba's cache for this package's functions (idempotent; see the module docstring)."""
    if getattr(caching.Cache, "_amrls_installed", False):
        return
    caching.Cache.load_overload = _load_or_discard(caching.Cache.load_overload)
    caching.Cache.save_overload = _save_or_skip(caching.Cache.save_overload)
    classes = caching.CacheImpl._locator_classes
    classes[classes.index(caching.InTreeCacheLocator)] = ForeignInTreeCacheLocator
    after_provided = classes.index(caching.UserProvidedCacheLocator) + 1
    classes[after_provided:after_provided] = [ReadOnlyProvidedCacheLocator, UserCacheLocator]
    classes.append(TemporaryCacheLocator)
    caching.Cache._amrls_installed = True


def own_cache_folders() -> list[Path]:
    """The folders that hold amrls's kernels and nothing else: the per-user cache folder (every amrls and numba
    version's subfolder) and the temporary fallback (``$NUMBA_CACHE_DIR``, shared with other code, is not one)."""
    return [user_cache_root().parent, _temporary_root()]
