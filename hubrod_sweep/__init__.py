"""hubrod_sweep: parameter sweeps of a rotating hub carrying a flexible rod with a point mass."""

from hubrod_sweep.numba_cache import drop_stale_caches
from hubrod_sweep.version import __version__

drop_stale_caches()  # (before any kernel's cache is loaded: see numba_cache)


def run(study, **overrides):
    """Run a study and return its Dataset (see ``hubrod_sweep.api.run``)."""
    from hubrod_sweep.api import run as _run

    return _run(study, **overrides)


__all__ = ["__version__", "run"]
