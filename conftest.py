"""Test-session set-up shared by tests/ and the doctests in evrctl/."""

from __future__ import annotations

import os

# Small dense linear algebra dominates the tests; BLAS threads only add contention on the
# 2-core CI machine. Set before numpy is imported by any test module.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ.setdefault("MPLBACKEND", "Agg")
