"""Bounds on every size-like input, so that a study too large to run is refused up front.

Each bound keeps one resource of a run within what a workstation holds: the study file
read into memory, the case grid planned in memory (about 50 bytes per case), the work and
memory of one case, and the bytes of the output. A study beyond a bound is refused with a
ConfigError (exit 2) saying the size it would take and how to reduce it.
"""

from __future__ import annotations

MAX_STUDY_BYTES = 1 << 20  # size of a study file [bytes]
MAX_KEY_DEPTH = 100  # parts of a dotted key or table header (a TOML parser's cost grows fast)
MAX_NAME_LENGTH = 200  # characters of a study name (it names the output file)
MAX_AXIS_VALUES = 100_000  # values of one sweep axis
MAX_CASES = 10_000_000  # cases of a grid (the product of the axis lengths)
MAX_STEPS_PER_CASE = 10**9  # time steps of one case: t_end / dt
MAX_SAMPLES_PER_CASE = 10**7  # stored samples of one case: t_end / save_dt + 1
MAX_MODE_COUNT = 1000  # [modes] count: frequencies reported per case
MAX_CASE_BYTES = 1 << 30  # one case's part of the output [bytes]
MAX_OUTPUT_BYTES = 1 << 40  # the whole output, uncompressed [bytes]


def format_bytes(n: float) -> str:
    """``n`` bytes in binary units: ``'512 B'``, ``'1.5 GiB'``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    raise AssertionError("unreachable")
