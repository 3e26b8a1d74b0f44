"""Stale numba caches are dropped when a kernel source changes."""

from __future__ import annotations

import pathlib

from hubrod_sweep.numba_cache import SOURCES_STAMP, drop_stale_caches


def test_caches_go_when_any_kernel_source_changes(tmp_path):
    """numba keys a cached kernel by its own file only; the stamp of all the sources makes
    an edit of any one of them drop every cache file (and only then)."""
    (tmp_path / "callee.py").write_text("x = 1\n")
    (tmp_path / "caller.py").write_text("y = 2\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()

    def cached() -> list[str]:
        for name in ("caller.f-10.py311.nbi", "caller.f-10.py311.1.nbc"):
            (cache / name).write_bytes(b"")
        return sorted(p.name for p in cache.iterdir() if p.suffix in (".nbi", ".nbc"))

    cached()
    assert drop_stale_caches(tmp_path)  # (no stamp yet: the caches are of unknown sources)
    assert not any(p.suffix in (".nbi", ".nbc") for p in cache.iterdir())
    assert (cache / SOURCES_STAMP).exists()
    kept = cached()
    assert not drop_stale_caches(tmp_path)  # nothing changed: the caches stay
    assert sorted(p.name for p in cache.iterdir() if p.suffix in (".nbi", ".nbc")) == kept
    (tmp_path / "callee.py").write_text("x = 3\n")  # the callee's file, not the caller's
    assert drop_stale_caches(tmp_path)
    assert not any(p.suffix in (".nbi", ".nbc") for p in cache.iterdir())
    assert not drop_stale_caches(tmp_path)


def test_caches_in_sub_folders_go_when_a_source_in_any_folder_changes(tmp_path):
    """Kernels grouped in sub-folders: the stamp covers every source below the folder, and
    an edit of any one drops the cache files of every folder."""
    sub = tmp_path / "rk4"
    sub.mkdir()
    (tmp_path / "shared.py").write_text("x = 1\n")
    (sub / "step.py").write_text("y = 2\n")
    caches = [tmp_path / "__pycache__", sub / "__pycache__"]
    for cache in caches:
        cache.mkdir()

    def cached() -> list[pathlib.Path]:
        files = [cache / "step.f-10.py311.nbi" for cache in caches]
        for path in files:
            path.write_bytes(b"")
        return files

    cached()
    assert drop_stale_caches(tmp_path)
    files = cached()
    assert not drop_stale_caches(tmp_path)
    assert all(path.exists() for path in files)
    (sub / "step.py").write_text("y = 3\n")
    assert drop_stale_caches(tmp_path)
    assert not any(path.exists() for path in files)
    cached()
    (tmp_path / "shared.py").write_text("x = 2\n")
    assert drop_stale_caches(tmp_path)
    assert not any(path.exists() for path in files)


def test_the_packages_own_stamp_is_current():
    """Importing the kernels stamped their folder with its present sources."""
    assert not drop_stale_caches()


def test_compile_notice_says_once_that_kernels_compile():
    """Inside the block, the first compilation prints the note once (a second one says
    nothing more, and both are counted); a kernel already compiled or loaded says nothing,
    and nothing is said once the block is left."""
    import io

    import numba

    from hubrod_sweep.numba_cache import COMPILE_NOTICE, compile_notice

    def fresh():  # a new function each time: never in numba's cache
        return numba.njit(lambda x: x + 1)

    warm = fresh()
    warm(1)
    stream = io.StringIO()
    with compile_notice(stream) as started:
        warm(2)  # (compiled before the block)
        assert stream.getvalue() == "" and started.started == 0 and started.seconds == 0
        fresh()(1)
        fresh()(1.5)
        assert started.started == 2 and started.seconds > 0
    assert stream.getvalue() == COMPILE_NOTICE + "\n"
    fresh()(3)
    assert stream.getvalue() == COMPILE_NOTICE + "\n"  # (the listener is gone)
