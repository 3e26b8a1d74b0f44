"""Follow README.md top to bottom as a new user would, on a fresh clone and virtual
environment, and time every step.

    python benchmarks/readme_walkthrough.py [--skip-test-suite] [--out DIR]

Clones this repository's committed HEAD into a temporary directory, makes a fresh virtual
environment there (``python -m venv``), then runs each code block of README.md in order,
in the clone: ``sh`` blocks line by line with the environment's python first on PATH
(the set-up commands' ``pip install`` included), ``toml`` blocks written to
``<name>.toml`` and run through the command line, ``python`` blocks in one interpreter of
the environment, each timed. ``--help`` is timed too. ``--skip-test-suite`` leaves out the
test command's ``python -m pytest`` (CI runs it on a clean clone anyway) and says so.

Writes ``readme_walkthrough.md`` to ``results/benchmarks`` (or ``--out``): each step, its
wall time and its exit status.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import time
import tomllib

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
BLOCK = re.compile(r"```(\w+)\n(.*?)```", re.S)
# Runs each python block in one namespace and prints its wall time as JSON lines.
PYTHON_DRIVER = """
import json, sys, time
namespace = {}
for block in json.load(open(sys.argv[1])):
    t0 = time.perf_counter()
    exec(compile(block, "README.md", "exec"), namespace)
    print(json.dumps({"seconds": time.perf_counter() - t0}), flush=True)
"""


def timed(cmd: str, cwd: pathlib.Path, env: dict) -> tuple[float, int, str]:
    """Wall seconds, exit status and the last line of output of one shell command."""
    t0 = time.perf_counter()
    done = subprocess.run(cmd, shell=True, cwd=cwd, env=env, capture_output=True, text=True)
    lines = (done.stdout + done.stderr).strip().splitlines()
    return time.perf_counter() - t0, done.returncode, lines[-1] if lines else ""


def steps(readme: str, skip_suite: bool) -> list[tuple[str, str]]:
    """(kind, text) of every step: each sh line, each toml study, the python blocks."""
    out = []
    for kind, body in BLOCK.findall(readme):
        if kind == "sh":
            for line in body.strip().splitlines():
                if skip_suite and line.endswith("&& python -m pytest"):
                    line = line.removesuffix(" && python -m pytest")
                out.append(("sh", line))
        elif kind in ("toml", "python"):
            out.append((kind, body))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--skip-test-suite", action="store_true")
    parser.add_argument("--out", type=pathlib.Path, default=OUT_DIR)
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        clone, venv = pathlib.Path(tmp) / "clone", pathlib.Path(tmp) / "venv"
        for label, cmd in (
            ("git clone", f"git clone -q {ROOT} {clone}"),
            ("python -m venv", f"{sys.executable} -m venv {venv}"),
        ):
            rows.append((label, *timed(cmd, pathlib.Path(tmp), dict(os.environ))))
        env = {**os.environ, "PATH": f"{venv / 'bin'}{os.pathsep}{os.environ['PATH']}"}
        env.pop("PYTHONPATH", None)
        readme = (clone / "README.md").read_text()
        python_blocks = []
        for kind, text in steps(readme, args.skip_test_suite):
            if kind == "sh":
                rows.append((text, *timed(text, clone, env)))
            elif kind == "toml":
                name = tomllib.loads(text)["study"]["name"]
                (clone / f"{name}.toml").write_text(text)
                cmd = f"python -m hubrod_sweep {name}.toml --quiet"
                rows.append((f"[toml] {cmd}", *timed(cmd, clone, env)))
            else:
                python_blocks.append(text)
        rows.append(("python -m hubrod_sweep --help", *timed(
            "python -m hubrod_sweep --help", clone, env)))  # fmt: skip
        blocks = pathlib.Path(tmp) / "blocks.json"
        blocks.write_text(json.dumps(python_blocks))
        driver = pathlib.Path(tmp) / "driver.py"
        driver.write_text(PYTHON_DRIVER)
        t0 = time.perf_counter()
        done = subprocess.run(
            ["python", str(driver), str(blocks)], cwd=clone, env=env, capture_output=True,
            text=True,
        )  # fmt: skip
        times = [json.loads(x)["seconds"] for x in done.stdout.splitlines() if x.startswith("{")]
        for i, block in enumerate(python_blocks):
            first = block.strip().splitlines()[0]
            seconds = times[i] if i < len(times) else float("nan")
            rows.append((f"[python block {i + 1}] {first}", seconds, done.returncode, ""))
        total = time.perf_counter() - t0
        rows.append(("python blocks, interpreter included", total, done.returncode, ""))
    write(args.out, rows, args.skip_test_suite)
    return 0 if all(r[2] == 0 for r in rows) else 1


def write(out: pathlib.Path, rows: list, skipped: bool) -> None:
    out.mkdir(parents=True, exist_ok=True)
    lines = ["| step | wall time | exit status |", "| --- | --- | --- |"]
    lines += [f"| `{step}` | {seconds:.2f} s | {status} |" for step, seconds, status, _ in rows]
    if skipped:
        lines.append("")
        lines.append("The test command ran without its `python -m pytest` (`--skip-test-suite`).")
    (out / "readme_walkthrough.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
