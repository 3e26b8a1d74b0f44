"""hubrod_sweep: parameter sweeps of a rotating hub carrying a flexible rod with a point mass.

``hubrod_sweep.run(study, ...)`` runs a study and returns its ``xarray.Dataset``
(``api.run``); ``hubrod_sweep.sensitivity(ds, of=...)`` its Sobol indices over a saltelli
sample (``analysis.sensitivity``); ``hubrod_sweep.ConfigError`` is the one error of an
invalid study; ``hubrod_sweep.to_si(ds)`` converts the outputs of a study given in SI
units to SI (``output.si.to_si``). They are loaded on first use, so that importing the
package (and the command line's ``--help``) stays cheap.
"""

from typing import Any

from hubrod_sweep.numba_cache import drop_stale_caches
from hubrod_sweep.version import __version__

drop_stale_caches()  # (before any kernel's cache is loaded: see numba_cache)


def __getattr__(name: str) -> Any:
    if name == "run":
        from hubrod_sweep.api import run

        return run
    if name == "sensitivity":
        from hubrod_sweep.analysis.sensitivity import sensitivity

        return sensitivity
    if name == "ConfigError":
        from hubrod_sweep.study.vocabulary import ConfigError

        return ConfigError
    if name == "to_si":
        from hubrod_sweep.output.si import to_si

        return to_si
    raise AttributeError(f"module 'hubrod_sweep' has no attribute {name!r}")


__all__ = ["ConfigError", "__version__", "run", "sensitivity", "to_si"]
