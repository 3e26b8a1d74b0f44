"""The command line: ``python -m hubrod_sweep STUDY.toml [options]`` (README.md).

``main`` dispatches on its first argument: a word in ``SUBCOMMANDS`` (``plot``, ``sensitivity``)
goes to that handler; anything else is a study file run by :func:`run_study`.
"""

from __future__ import annotations

import argparse
import errno
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from hubrod_sweep.version import __version__

if TYPE_CHECKING:
    from hubrod_sweep import api

# The engine is imported late, so that --help and a refused study answer at once; xarray and
# dask only by the runs that need them (api).

PROG = "python -m hubrod_sweep"
EXIT_OK = 0  # the run finished (diverged cases only show in their status)
EXIT_FAILED = 1  # the run itself failed
EXIT_INVALID = 2  # invalid input: study file, option or output path
EXIT_INTERRUPTED = 130  # stopped by Ctrl-C; finished chunks are kept for --resume
# Errors of failed cases (status CASE_ERROR) printed after the summary line.
ERRORS_SHOWN = 3


# First-argument subcommands -> handler(argv) -> exit status; others are study files.
def _plot(argv: Sequence[str]) -> int:
    from hubrod_sweep.output import plot  # matplotlib only when plotting

    return plot.main(list(argv))


def _sensitivity(argv: Sequence[str]) -> int:
    from hubrod_sweep.analysis import sensitivity

    return sensitivity.main(list(argv))


SUBCOMMANDS: dict[str, Callable[[Sequence[str]], int]] = {
    "plot": _plot,
    "sensitivity": _sensitivity,
}

DESCRIPTION = """\
Run a hubrod_sweep study: every case of the study's [sweep] grid (the Cartesian product of
the swept inputs, in the order the file lists them) or [sample] design, in parallel on this
process's threads (on dask worker processes where long work is mostly Python, or on a named
scheduler), written to one labelled NetCDF file. To draw its figures afterwards:
python -m hubrod_sweep plot FILE.nc [--output-dir DIR] (see plot --help); Sobol indices of
a [sample] design = 'saltelli' study: python -m hubrod_sweep sensitivity FILE.nc --of NAME."""

EPILOG = f"""\
output file:
  --output PATH if given, else [study].output from the study file, else
  results/<study name>.nc (relative to the working directory). The parent directory is
  created. The file is written under a temporary name next to it and renamed when
  complete, so it never exists half-written. While a run is going, finished chunks are
  kept in <output stem>.ckpt/ (removed once the file is written; a directory of that
  name this engine did not make is refused, never reused or removed).

exit status:
  {EXIT_OK}    the run finished; cases that diverged are not failures of the run, they get a
       non-zero `status` in the output (the summary line counts them)
  {EXIT_FAILED}    the run itself failed (worker error, scheduler unreachable, disk full, ...)
  {EXIT_INVALID}    invalid input: one line on stderr naming the file, key, value and problem
  {EXIT_INTERRUPTED}  interrupted (Ctrl-C): rerun with --resume to continue

examples:
  {PROG} studies/example_sweep.toml
  {PROG} studies/example_sweep.toml --dry-run
  {PROG} big.toml --output /scratch/big.nc --workers 8 --quiet
  {PROG} big.toml --scheduler tcp://10.0.0.5:8786"""


class _UsageError(Exception):
    """A bad command line (raised instead of argparse's usage-and-exit)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(message)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, not {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, not {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, not {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, not {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the study runner."""
    parser = _Parser(
        prog=PROG,
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("study", metavar="STUDY.toml", help="the study file to run")
    parser.add_argument(
        "--output",
        metavar="PATH",
        help="NetCDF file to write (default: [study].output, else results/<name>.nc)",
    )
    parser.add_argument(
        "--workers",
        metavar="K",
        type=_positive_int,
        help="local parallel workers (default: the machine's cores); ignored with --scheduler",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on an existing dask.distributed scheduler, e.g. tcp://host:8786 (its "
        "workers need hubrod_sweep installed)",
    )
    parser.add_argument(
        "--worker-timeout",
        metavar="S",
        type=_positive_float,
        help="give up (exit 1, finished chunks kept for --resume) when no dask worker has been "
        "connected for S seconds (default: 60)",
    )
    kind = parser.add_mutually_exclusive_group()
    kind.add_argument(
        "--processes",
        dest="processes",
        action="store_const",
        const=True,
        help="local workers are processes (one thread each); the default for runs "
        "estimated at 20 s or more of one-core work, unless their kernels take whole chunks "
        "and Python is a small share of it",
    )
    kind.add_argument(
        "--threads",
        dest="processes",
        action="store_const",
        const=False,
        help="local workers are dask threads of this process. By default, runs that threads "
        "suit go on a pool of this process's threads without dask (one thread for a run "
        "estimated at under 0.5 s)",
    )
    parser.add_argument(
        "--chunk-size",
        metavar="C",
        type=_positive_int,
        help="cases per dask task (default: about 0.25 s of work per task)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted run writing the same output: chunks kept in "
        "<output stem>.ckpt/ are reused, the rest are run (without a sidecar the whole grid "
        "runs); refused (exit 2) if the study changed since the interrupted run",
    )
    parser.add_argument(
        "--dry-run",
        action="store_true",
        help="validate the study, print the case count, the grid and the output path; run nothing",
    )
    parser.add_argument(
        "--quiet",
        action="store_true",
        help="no start line, no progress bar (it shows only on a terminal, for runs longer "
        "than a couple of seconds) and no note when numba compiles kernels (their first use "
        "on a machine); the one-line summary is still printed",
    )
    parser.add_argument("--version", action="version", version=f"hubrod_sweep {__version__}")
    return parser


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _dry_run(prepared: api.Prepared, output: str) -> None:
    from hubrod_sweep.execute.progress import format_seconds
    from hubrod_sweep.plan.chunks import estimate_seconds
    from hubrod_sweep.plan.grid import describe
    from hubrod_sweep.study.limits import format_bytes

    study, layout = prepared.study, prepared.layout
    print(f"study {study.info.name} from {study.source}: store = {study.info.store!r}")
    if study.system.physical:  # what the SI tables convert to
        base = prepared.grid.base
        names = ("alpha", "beta", "delta", "eta_h", "eta_1", "gamma0", "T", "t_end", "dt")
        shown = ", ".join(f"{k} = {base[k]:.6g}" for k in names if isinstance(base.get(k), float))
        print(f"from SI: {shown}; time scale {study.system.time_scale:.6g} 1/s")
    for line in describe(prepared.grid):
        print(line)
    print(f"variables: {', '.join(layout.variables)}")
    print(f"estimated work: {format_seconds(estimate_seconds(prepared.grid))} on one core")
    size = format_bytes(layout.nbytes())
    print(f"output size: {size} uncompressed ({format_bytes(layout.case_bytes())} a case)")
    print(f"output: {output}")


def run_study(argv: Sequence[str]) -> int:
    """Run (or with --dry-run describe) a study from the arguments after the program name;
    return the exit status (``EXIT_*``)."""
    try:
        args = build_parser().parse_args(argv)
    except _UsageError as exc:
        print(f"error: {_one_line(exc)} (see {PROG} --help)", file=sys.stderr)
        return EXIT_INVALID
    from hubrod_sweep.study.load import ConfigError, load_study

    try:
        study = load_study(args.study)
        if not args.quiet and not args.dry_run:  # (a terminal or not: never a silent start)
            noun = "case" if study.n_cases == 1 else "cases"
            print(f"{study.info.name}: {study.n_cases} {noun} ({study.info.scene} scene); "
                  "starting the engine ...", file=sys.stderr, flush=True)  # fmt: skip
        from hubrod_sweep import api, numba_cache

        prepared = api.prepare(study)
        path = api.output_path(prepared.study, args.output)
        if args.dry_run:
            _dry_run(prepared, str(path))
            return EXIT_OK
        with numba_cache.compile_notice(quiet=args.quiet) as compiled:
            _, summary = api.execute(
                prepared,
                output=path,
                workers=args.workers,
                scheduler=args.scheduler,
                progress=not args.quiet and sys.stderr.isatty(),
                resume=args.resume,
                chunk_size=args.chunk_size,
                processes=args.processes,
                worker_timeout=args.worker_timeout,
                open_result=False,
            )
        summary.compile_seconds = compiled.seconds
    except ConfigError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        print("error: interrupted; rerun with --resume to continue", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:
        if exc.errno != errno.ENOSPC:
            print(f"error: run failed: {type(exc).__name__}: {_one_line(exc)}", file=sys.stderr)
            return EXIT_FAILED
        where = f" writing {exc.filename}" if exc.filename else ""
        print(f"error: run failed: no space left on device{where}; free space and rerun "
              "with --resume (finished chunks are kept)", file=sys.stderr)  # fmt: skip
        return EXIT_FAILED
    except Exception as exc:
        kind = "" if getattr(exc, "one_line", False) else f"{type(exc).__name__}: "
        print(f"error: run failed: {kind}{_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILED
    print(summary.line())
    for case, message in sorted(summary.errors.items())[:ERRORS_SHOWN]:
        print(f"  case {case}: {_one_line(message)}", file=sys.stderr)
    if len(summary.errors) > ERRORS_SHOWN:
        print(f"  ... all {len(summary.errors)} in the file's case_errors", file=sys.stderr)
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m hubrod_sweep`` and the ``hubrod-sweep`` script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in SUBCOMMANDS:
        return SUBCOMMANDS[argv[0]](argv[1:])
    return run_study(argv)
