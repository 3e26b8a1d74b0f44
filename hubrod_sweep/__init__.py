"""hubrod_sweep: parameter sweeps of a rotating hub carrying a flexible rod with a point mass."""

from importlib.metadata import PackageNotFoundError, version

from hubrod_sweep.numba_cache import drop_stale_caches

drop_stale_caches()  # (before any kernel's cache is loaded: see numba_cache)

try:
    __version__ = version("hubrod_sweep")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"


def run(study, **overrides):
    """Run a study and return its Dataset (see ``hubrod_sweep.api.run``)."""
    from hubrod_sweep.api import run as _run

    return _run(study, **overrides)


__all__ = ["__version__", "run"]
