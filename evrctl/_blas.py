"""Single-threaded BLAS for reproducible sweep cells.

Multi-threaded OpenBLAS sums in an order that depends on the thread count and the
scheduling, so the same cell can give (slightly) different numbers in a process pool,
on a Dask worker and inline; a sweep runs one cell per core anyway. This limits every
OpenBLAS loaded in the process (NumPy's and SciPy's bundled copies) to one thread for
the duration of a ``with`` block, through their ``*_set_num_threads`` entry points.
Elsewhere (no ``/proc/self/maps``, another BLAS) it does nothing.
"""

from __future__ import annotations

import ctypes
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["single_threaded_blas"]

_SETTERS = ("openblas_set_num_threads", "openblas_set_num_threads64_",
            "scipy_openblas_set_num_threads", "scipy_openblas_set_num_threads64_")


def _openblas_libraries() -> list[str]:
    try:
        with open("/proc/self/maps") as fh:
            paths = {line.split()[-1] for line in fh if "openblas" in line.lower()}
    except OSError:
        return []
    return sorted(p for p in paths if p.startswith("/"))


def _handles() -> list[tuple[object, object]]:
    out = []
    for path in _openblas_libraries():
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _SETTERS:
            setter = getattr(lib, name, None)
            getter = getattr(lib, name.replace("set_num", "get_num"), None)
            if setter is not None and getter is not None:
                out.append((setter, getter))
    return out


@contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Run the block with every loaded OpenBLAS on one thread (restored afterwards).

    Examples
    --------
    >>> import numpy as np
    >>> with single_threaded_blas():
    ...     float(np.ones((3, 3)) @ np.ones(3) @ np.ones(3))
    9.0
    """
    handles = _handles()
    saved = []
    for setter, getter in handles:
        try:
            saved.append((setter, int(getter())))  # type: ignore[operator]
            setter(1)  # type: ignore[operator]
        except (OSError, ValueError, TypeError):
            continue
    try:
        yield
    finally:
        for setter, n in saved:
            try:
                setter(n)  # type: ignore[operator]
            except (OSError, ValueError, TypeError):
                pass
