"""Uncertainty of :func:`~evrctl.identification.impulse.fit_impulse_response` (private).

Delta-method propagation of the parameter covariance to the embodied quantities of eq.
17 (DC-gain scale) — ``distance = 1/DC``, ``gravity = (g_b/d)/(DC/d)``, ``v0``, ``offset`` —
and the variance of structured pixel quantisation (:class:`_Quantisation`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from evrctl.exceptions import ArgumentError, ArgumentTypeError, EstimationError

FloatArray = NDArray[np.float64]

_N_HARMONICS = 64


class _Quantisation:
    """Variance added by structured pixel quantisation (random quantisation phase).

    A quantised measurement ``round(p + Δ) - Δ`` has the error ``e_t = saw(p_t + Δ)``, a
    deterministic function of the true position: correlated with the regressors and not
    visible in the residuals. For a phase ``Δ`` uniform on ``[0, 1)`` (in quanta) the
    errors have covariance ``q² R(p_t - p_s)``, ``R(δ) = 1/12 - {δ}(1 - {δ})/2``. The
    white part (``1/12`` on the diagonal) is already in the residual variance; the
    correlated excess is added here through the estimator's influence rows ``k``:
    ``q² max(0, k' (R - I/12) k)``, evaluated in O(N) per quantity from the Fourier
    series of ``R`` (64 harmonics), with ``p_t`` the model's prediction.

    A periodic error of period ``q`` that is not a sawtooth (a sub-pixel estimator's
    position-dependent bias) is modelled with the same spectrum scaled to its rms
    ``sigma``: ``power = 12 sigma²`` replaces ``q²`` (the sawtooth's ``12 (q²/12)``).
    """

    def __init__(self, q: float, predicted: FloatArray, influence: FloatArray,
                 power: float | None = None) -> None:
        """Precompute the harmonics of ``predicted / q`` and their projections."""
        # R(δ) = Σ_{m>=1} cos(2π m δ) / (2 π² m²): k'Rk = Σ_m |Σ_t k_t e^{2πi m p_t}|² / (2π²m²)
        m = np.arange(1, _N_HARMONICS + 1, dtype=np.float64)
        self.weights = 1.0 / (2.0 * np.pi**2 * m**2)
        self.white = float(self.weights.sum())  # ≈ 1/12, the diagonal of R
        ang = 2.0 * np.pi * (predicted / q)
        z = np.exp(1j * ang)
        zm = np.empty((m.size, z.size), dtype=np.complex128)  # z^m, (M, N), row by row
        zm[0] = z  # (4x faster than np.cumprod along the broadcast axis)
        for k in range(1, m.size):
            np.multiply(zm[k - 1], z, out=zm[k])
        self._zr = zm.real.copy()
        self._zi = zm.imag.copy()
        self.q = q
        #: ``12 x`` the error variance: ``q²`` for the sawtooth of quantum ``q``
        self.power = q**2 if power is None else float(power)
        infl = np.ascontiguousarray(influence)
        # project once: every requested variance is then a small quadratic form
        self._fr = self._zr @ infl
        self._fi = self._zi @ infl
        self._gram = infl.T @ infl

    def quad(self, k: FloatArray) -> float:
        """``q² max(0, k' (R - I/12) k)`` for an influence vector ``k`` over the frames."""
        fr = self._zr @ k
        fi = self._zi @ k
        corr = float(self.weights @ (fr * fr + fi * fi)) - self.white * float(k @ k)
        return self.power * max(0.0, corr)

    def variance(self, grad: FloatArray) -> float:
        """Quantisation variance of the linear functional ``grad`` of the parameters."""
        fr = self._fr @ grad
        fi = self._fi @ grad
        corr = float(self.weights @ (fr * fr + fi * fi)) - self.white * float(
            grad @ self._gram @ grad
        )
        return self.power * max(0.0, corr)


def _detect_quantum(y: FloatArray) -> float | None:
    """Common quantum of the measurement values (pixel lattice), or ``None``."""
    v = np.unique(y)
    if v.size < 3 or v.size > 0.5 * y.size:
        return None
    d = np.diff(v)
    q = float(d.min())
    if not q > 0:
        return None
    ratio = d / q
    if np.all(np.abs(ratio - np.round(ratio)) < 1e-4):
        return q
    return None


def _quantiser(
    quantization: float | str | tuple[float, float] | None, y: FloatArray,
    predicted: FloatArray, influence: FloatArray
) -> _Quantisation | None:
    if quantization is None:
        return None
    if isinstance(quantization, str):
        if quantization != "auto":
            raise ArgumentError(
                "quantization", None, f"quantization must be a float, a (period, rms) pair, "
                f"'auto' or None, got {quantization!r}"
            )
        q = _detect_quantum(y)
        return None if q is None else _Quantisation(q, predicted, influence)
    pair = np.asarray(quantization, dtype=object).ravel()
    numbers = [isinstance(v, (int, float, np.integer, np.floating))
               and not isinstance(v, (bool, np.bool_)) for v in pair]
    if pair.size not in (1, 2) or not all(numbers):
        raise ArgumentTypeError(
            "quantization", "quantization must be a float, a (period, rms) pair of numbers, "
            f"'auto' or None, got {quantization!r}"
        )
    if pair.size == 1:
        q = float(pair[0])
        if not (np.isfinite(q) and q > 0):
            raise ArgumentError("quantization", None, f"quantization must be > 0, got {q!r}")
        return _Quantisation(q, predicted, influence)
    period, rms = float(pair[0]), float(pair[1])
    if not (np.isfinite(period) and period > 0 and np.isfinite(rms) and rms >= 0):
        raise ArgumentError(
            "quantization", None, f"(period, rms) must be finite with period > 0 and "
            f"rms >= 0, got {quantization!r}"
        )
    return _Quantisation(period, predicted, influence, power=12.0 * rms**2)


def _delta(
    grad: FloatArray, cov: FloatArray, quant: _Quantisation | None = None
) -> float:
    var = max(float(grad @ cov @ grad), 0.0)
    if quant is not None:
        var += quant.variance(grad)
    return float(np.sqrt(var))


def _derived(
    theta: FloatArray,
    cov: FloatArray,
    names: tuple[str, ...],
    W: FloatArray,
    u_bar: FloatArray,
    ref: int,
    quant: _Quantisation | None = None,
) -> dict[str, float]:
    """Embodied quantities and their delta-method std for one output.

    ``theta`` (p,) linear parameters, ``cov`` (p, p) their covariance (marginal over
    ``tau`` where applicable), ``W`` (n_in, p) the DC-gain functionals.
    """
    p = theta.size

    def e(name: str) -> FloatArray:
        v = np.zeros(p)
        if name in names:
            v[names.index(name)] = 1.0
        return v

    dc = W @ theta
    D = float(dc[ref])
    if not D > 0.0:
        raise EstimationError(
            f"the DC gain of G/d for input {ref} is {D:.3g} <= 0: every coefficient was driven "
            "to zero or negative, so no positive distance exists (hint: phi must increase in "
            "the direction in which positive u accelerates the camera; flip the sign of phi "
            "or of u, e.g. image rows grow downwards)",
            status="nonpositive_dc_gain",
        )
    q = float(e("gravity") @ theta)
    v = float(e("velocity") @ theta)
    o = float(e("offset") @ theta)
    gd = q + float(u_bar @ dc) if "gravity" in names else 0.0
    grav = gd / D
    g_grad = (e("gravity") + u_bar @ W) / D - grav * W[ref] / D if "gravity" in names else e("x")
    return {
        "dc": D,
        "dc_std": _delta(W[ref], cov, quant),
        "distance": 1.0 / D,
        "distance_std": _delta(-W[ref] / D**2, cov, quant),
        "gravity": grav,
        "gravity_std": _delta(g_grad, cov, quant),
        "v0": v / D,
        "v0_std": _delta(e("velocity") / D - (v / D) * W[ref] / D, cov, quant),
        "offset": o / D,
        "offset_std": _delta(e("offset") / D - (o / D) * W[ref] / D, cov, quant),
    }
