"""Validated signals and the exact integrals every embodied estimator is built on.

The embodied estimators compare what the camera sees with what the motor did. The motor
side enters through double integrals of the command (eqs. 11 (unbiased embodied estimator)
and 16 (sliding-window actuator fit) of the paper),

.. math::

    J(t) = \\int_{t_0}^{t} \\int_{t_0}^{\\sigma} u(\\sigma_2)\\, d\\sigma_2\\, d\\sigma ,

and, for lagged actuators on an impulse-response basis, through the basis-filtered double
integrals ``(f_k * J)(t)``. This module computes both **exactly** for commands that are
zero-order held (``hold="zoh"``, the default) or linearly interpolated (``hold="linear"``)
between their own, possibly irregular, sample times ``t_u``, and evaluates them at arbitrary
query times (camera frames fall between control samples). The basis filtering is a
first-order recursion per exponential (O(N) per basis function) — never a dense
convolution matrix.

Conventions
-----------
* Control samples ``(t_u, u)``: ``t_u`` strictly increasing; ``u`` of shape ``(M,)`` or
  ``(n_in, M)``. The command is zero before ``t_u[0]`` (the robot had not been commanded)
  and holds its last value after ``t_u[-1]``.
* Query times may lie anywhere, also before the origin ``t0`` (the integral then runs
  backwards; the identity ``J(t) = I_2(t) - I_2(t_0) - I_1(t_0)(t - t_0)`` holds for all
  ``t``).
* Integrals are accumulated from the control sample just before the earliest time
  involved, not from the start of the log, so a short window at the end of an hour-long
  log is as well conditioned as one at its start.

Examples
--------
A unit step held from ``t = 0`` has double integral ``t^2 / 2``:

>>> import numpy as np
>>> from evrctl.identification.signals import double_integral
>>> t_u = np.array([0.0, 0.5, 1.3])
>>> u = np.ones(3)
>>> double_integral(t_u, u, [1.0, 2.0], t0=0.0)
array([[0.5, 2. ]])
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from evrctl.exceptions import (
    ArgumentError,
    ArgumentTypeError,
    NonFiniteError,
    ShapeError,
)
from evrctl.models._simulate import (
    Hold,
    check_count,
    check_hold,
    check_scalar,
    check_time,
    real_array,
)

if TYPE_CHECKING:
    from evrctl.models.basis import ExponentialBasis, FIRBasis

__all__ = [
    "Hold",
    "as_signals",
    "as_time",
    "basis_filtered_double_integral",
    "double_integral",
    "drop_nonfinite",
    "exponential_filter",
    "integrals",
    "validate_samples",
]

FloatArray = NDArray[np.float64]

_UNIFORM_RTOL = 1e-10


# ---------------------------------------------------------------------------- validation


def as_time(t: ArrayLike, name: str = "t", *, min_length: int = 1) -> FloatArray:
    """Validate a time vector: 1-D, finite, strictly increasing.

    Parameters
    ----------
    t : array_like
        Sample times (s).
    name : str
        Argument name used in error messages.
    min_length : int
        Minimum number of samples.

    Returns
    -------
    ndarray
        ``t`` as a contiguous float64 array.

    Raises
    ------
    ShapeError
        If ``t`` is not 1-D or is shorter than ``min_length``.
    NonFiniteError
        If ``t`` contains NaN or infinity (the first offending index is named).
    NonIncreasingTimeError
        If ``t`` is not strictly increasing (the first offending index is named).

    Examples
    --------
    >>> as_time([0.0, 0.1, 0.1])
    Traceback (most recent call last):
    ...
    evrctl.exceptions.NonIncreasingTimeError: t must be strictly increasing: t[2] = 0.1 ...
    """
    return np.ascontiguousarray(check_time(t, name, min_length=min_length))


def as_signals(
    x: ArrayLike, n_samples: int | None = None, name: str = "u", *, finite: bool = True
) -> FloatArray:
    """Validate a signal array and return it as ``(n_signals, n_samples)``.

    Parameters
    ----------
    x : array_like
        Shape ``(N,)`` for one signal or ``(n_signals, N)`` (python-control convention).
    n_samples : int, optional
        Required number of samples ``N`` (length of the matching time vector).
    name : str
        Argument name used in error messages.
    finite : bool
        Require all values to be finite.

    Returns
    -------
    ndarray
        Float64 array of shape ``(n_signals, N)``.

    Raises
    ------
    ShapeError
        Wrong number of dimensions or a length that does not match ``n_samples``.
    NonFiniteError
        NaN or infinity where finite values are required.

    Examples
    --------
    >>> as_signals([1.0, 2.0, 3.0], 3).shape
    (1, 3)
    """
    arr = real_array(x, name)
    if arr.ndim == 0:
        raise ShapeError(name, None, f"{name} must be 1-D or 2-D, got a scalar")
    if arr.ndim == 1:
        arr = arr[np.newaxis, :]
    elif arr.ndim != 2:
        raise ShapeError(name, None, f"{name} must be 1-D or 2-D, got shape {arr.shape}")
    if n_samples is not None and arr.shape[1] != n_samples:
        raise ShapeError(
            name,
            None,
            f"{name} has {arr.shape[1]} samples along its last axis but its time vector has "
            f"{n_samples}",
        )
    if finite:
        bad = ~np.isfinite(arr)
        if bad.any():
            flat = int(np.argmax(bad))
            i, j = divmod(flat, arr.shape[1])
            where: int | tuple[int, int] = j if arr.shape[0] == 1 else (i, j)
            raise NonFiniteError(name, where, f"{name}[{where}] = {arr[i, j]} is not finite")
    return np.ascontiguousarray(arr)


def validate_samples(
    t: ArrayLike, x: ArrayLike, *, t_name: str = "t", x_name: str = "u"
) -> tuple[FloatArray, FloatArray]:
    """Validate a sampled signal: time vector and values of matching length.

    Returns
    -------
    t : ndarray, shape (N,)
    x : ndarray, shape (n_signals, N)

    Examples
    --------
    >>> t, x = validate_samples([0, 1, 2], [[1, 2, 3], [4, 5, 6]])
    >>> x.shape
    (2, 3)
    """
    tt = as_time(t, t_name)
    return tt, as_signals(x, tt.size, x_name)


def _command_samples(
    t: ArrayLike, u: ArrayLike, t_u: ArrayLike | None
) -> tuple[FloatArray, FloatArray]:
    """Validated commands on their own clock ``t_u``, or on the frame clock ``t`` if None."""
    if t_u is None:
        return validate_samples(t, u, t_name="t", x_name="u")
    return validate_samples(t_u, u, t_name="t_u", x_name="u")


def drop_nonfinite(
    t: ArrayLike,
    x: ArrayLike,
    *,
    max_dropped: int | float | None = None,
    t_name: str = "t",
    x_name: str = "phi",
) -> tuple[FloatArray, FloatArray, int]:
    """Drop samples whose value is NaN/inf (e.g. frames where the target was lost).

    Parameters
    ----------
    t, x : array_like
        Times ``(N,)`` and values ``(N,)`` or ``(n, N)``; a sample is dropped when any of
        its components is not finite.
    max_dropped : int or float, optional
        Largest acceptable number of dropped samples (``>= 0``); a float in ``(0, 1)`` is
        a fraction of ``N``. ``None`` accepts any number as long as one sample remains.

    Returns
    -------
    t, x, n_dropped

    Raises
    ------
    ArgumentError
        When more than ``max_dropped`` samples are missing.

    Examples
    --------
    >>> t, x, n = drop_nonfinite([0, 1, 2], [1.0, float("nan"), 3.0])
    >>> t.tolist(), n
    ([0.0, 2.0], 1)
    """
    tt = as_time(t, t_name)
    xx = as_signals(x, tt.size, x_name, finite=False)
    good = np.isfinite(xx).all(axis=0)
    n_bad = int(tt.size - good.sum())
    limit = _drop_limit(max_dropped, tt.size)
    if n_bad > limit:
        first = int(np.argmax(~good))
        raise ArgumentError(
            x_name,
            first,
            f"{n_bad} of {tt.size} samples of {x_name} are missing (NaN/inf; first at index "
            f"{first}), more than the {limit:g} allowed (max_dropped)",
        )
    return tt[good], np.ascontiguousarray(xx[:, good]), n_bad


def _drop_limit(max_dropped: int | float | None, n: int) -> float:
    """The largest number of dropped samples ``max_dropped`` allows out of ``n``."""
    if max_dropped is None:
        return n - 1
    m = check_scalar(max_dropped, "max_dropped", nonnegative=True)
    if isinstance(max_dropped, (float, np.floating)) and 0 < m < 1:
        return m * n
    return m


#: Magnitudes of ``phi`` and ``u`` (their largest absolute value) that the impulse-response
#: estimators accept, and the largest ``|t|``: their Gram matrices hold products of up to
#: four such factors, which must stay inside the floating-point range.
MAGNITUDE_RANGE = (1e-60, 1e60)
TIME_RANGE = 1e15


def _check_magnitude(
    x: FloatArray, name: str, bounds: tuple[float, float] = MAGNITUDE_RANGE
) -> None:
    """Raise :class:`ArgumentError` when the finite values of ``x`` are outside ``bounds``
    (an all-zero ``x`` passes; its own checks decide)."""
    vals = np.abs(x[np.isfinite(x)])
    m = float(vals.max()) if vals.size else 0.0
    lo, hi = bounds
    if m > hi or 0.0 < m < lo:
        raise ArgumentError(
            name,
            None,
            f"{name} reaches {m:.3g}: its magnitude must lie in [{lo:g}, {hi:g}] for this "
            "estimator (rescale it; the estimates scale with it)",
        )


_SAFE_LOW, _SAFE_HIGH = 2.0**-60, 2.0**60


def _pow2_scale(x: FloatArray, top: float | None = None) -> float:
    """A power of two ``s`` with ``max|x s|`` in ``[0.5, 1)``; 1 when ``max|x|`` already lies in
    ``[2**-60, 2**60]`` (or ``x`` is all zero).

    Multiplying by a power of two is exact, so a computation run on ``x s`` and scaled
    back gives the same bits as on ``x`` whenever the latter neither overflows nor
    underflows, and a representable answer where it would (``top``: ``max |x|`` if the
    caller has it): the estimators normalise
    their signals with it before forming squares and products (1e300 and 1e-300 inputs
    then give the scaled answer instead of an overflow or a division by zero).
    """
    if top is not None:
        m = top  # max |x|, already known
    else:
        m = max(float(x.max()), -float(x.min())) if x.size else 0.0
    if not (m > 0.0 and math.isfinite(m)) or _SAFE_LOW <= m <= _SAFE_HIGH:
        return 1.0  # nothing to do: the squares and the powers of ratios stay in range
    return math.ldexp(1.0, -max(min(math.frexp(m)[1], 1000), -1000))


# ------------------------------------------------------------------ plain repeated integrals


def _interval_index(t_u: FloatArray, times: FloatArray) -> NDArray[np.intp]:
    """Index k of the control interval [t_u[k], t_u[k+1]) holding each time (-1 before)."""
    return np.searchsorted(t_u, times, side="right") - 1


def _slopes(
    tu: FloatArray, uu: FloatArray, k_lo: int, k_hi: int, hold: str
) -> tuple[FloatArray, FloatArray]:
    """Slopes of the intervals k_lo..k_hi-1 and k_lo..k_hi (the last one may be open)."""
    n_in, m = uu.shape
    full = np.zeros((n_in, k_hi - k_lo + 1))
    if hold == "linear":
        top = min(k_hi + 1, m - 1)
        if top > k_lo:
            du = np.diff(uu[:, k_lo : top + 1], axis=1)
            full[:, : top - k_lo] = du / np.diff(tu[k_lo : top + 1])
    return full[:, :-1], full


class _Anchor(NamedTuple):
    """The control knots spanned by a set of times, and each time inside its interval.

    Knots ``k_lo .. k_hi`` (``tk``, ``uk``; ``h`` and ``slope`` for the intervals between
    them, ``sl_full`` with the open last interval) hold every time; ``local`` indexes
    ``tk`` and ``s``, ``uq``, ``mq`` are the offset into the interval, the command and
    its slope there — all zero for times ``before`` the first control sample.
    """

    k_lo: int
    tk: FloatArray
    uk: FloatArray
    h: FloatArray
    slope: FloatArray
    sl_full: FloatArray
    before: NDArray[np.bool_]
    local: NDArray[np.intp]
    s: FloatArray
    uq: FloatArray
    mq: FloatArray


def _anchor(tu: FloatArray, uu: FloatArray, times: FloatArray, hold: str) -> _Anchor:
    """Locate validated ``times`` on the control grid (shared by the integral kernels)."""
    kq = _interval_index(tu, times)
    k_lo = max(int(kq.min()), 0)
    k_hi = max(int(kq.max()), 0)
    tk = tu[k_lo : k_hi + 1]
    uk = uu[:, k_lo : k_hi + 1]
    slope, sl_full = _slopes(tu, uu, k_lo, k_hi, hold)
    before = kq < 0
    local = np.clip(kq - k_lo, 0, tk.size - 1)
    return _Anchor(
        k_lo=k_lo,
        tk=tk,
        uk=uk,
        h=np.diff(tk),
        slope=slope,
        sl_full=sl_full,
        before=before,
        local=local,
        s=np.where(before, 0.0, times - tk[local]),
        uq=np.where(before, 0.0, uk[:, local]),
        mq=np.where(before, 0.0, sl_full[:, local]),
    )


def _query_times(t_query: ArrayLike, t0: float | None) -> tuple[FloatArray, float]:
    """Validated query times (flattened) and the integrals' origin (default their min)."""
    tq = real_array(t_query, "t_query").ravel()
    if not tq.size:
        raise ShapeError("t_query", None, "t_query is empty")
    if not np.isfinite(tq).all():
        i = int(np.argmax(~np.isfinite(tq)))
        raise NonFiniteError("t_query", i, f"t_query[{i}] = {tq[i]} is not finite")
    origin = float(tq.min()) if t0 is None else check_scalar(t0, "t0")
    return tq, origin


def integrals(
    t_u: ArrayLike,
    u: ArrayLike,
    t_query: ArrayLike,
    *,
    t0: float | None = None,
    hold: Hold = "zoh",
    order: int = 2,
) -> FloatArray:
    """Exact repeated integral of a held command, from ``t0`` to each query time.

    Computes ``I_n(t) = ∫_{t0}^{t} ∫_{t0}^{σ_1} ... u`` (``n = order`` nested integrals)
    for a command that is piecewise constant (``hold="zoh"``) or piecewise linear
    (``hold="linear"``) between its samples; the result is an exact piecewise polynomial.

    Parameters
    ----------
    t_u : array_like, shape (M,)
        Control sample times, strictly increasing.
    u : array_like, shape (M,) or (n_in, M)
        Commands.
    t_query : array_like, shape (N,)
        Times at which to evaluate the integral (any order, any position).
    t0 : float, optional
        Origin of the integrals; default ``t_query[0]`` (or ``min(t_query)``).
    hold : {"zoh", "linear"}
        Inter-sample behaviour of ``u``.
    order : {1, 2, 3}
        Number of nested integrals.

    Returns
    -------
    ndarray, shape (n_in, N)

    Examples
    --------
    >>> import numpy as np
    >>> t_u = np.array([0.0, 1.0, 2.0]); u = np.array([0.0, 1.0, 2.0])
    >>> integrals(t_u, u, [2.0], t0=0.0, hold="linear", order=2)   # ∬ t = t^3/6
    array([[1.33333333]])
    """
    check_hold(hold)
    if check_count(order, "order") not in (1, 2, 3):
        raise ArgumentError("order", None, f"order must be 1, 2 or 3, got {order!r}")
    tu, uu = validate_samples(t_u, u, t_name="t_u", x_name="u")
    tq, origin = _query_times(t_query, t0)
    return _poly_integrals_upto(tu, uu, np.append(tq, origin), origin, hold, order)[-1]


def double_integral(
    t_u: ArrayLike,
    u: ArrayLike,
    t_query: ArrayLike,
    *,
    t0: float | None = None,
    hold: Hold = "zoh",
) -> FloatArray:
    """Exact double integral ``∬_{t0} u`` of a held command at the query times.

    This is the motor-side regressor of eqs. 10 (biased embodied estimator) and
    11 (unbiased embodied estimator). See :func:`integrals` for the parameters.

    Returns
    -------
    ndarray, shape (n_in, N)

    Examples
    --------
    >>> import numpy as np
    >>> double_integral([0.0, 1.0], [2.0, 2.0], [0.0, 1.0, 3.0], t0=0.0)
    array([[0., 1., 9.]])
    """
    return integrals(t_u, u, t_query, t0=t0, hold=hold, order=2)


def _poly_integrals_upto(
    tu: FloatArray,
    uu: FloatArray,
    times: FloatArray,
    origin: float,
    hold: str,
    order: int,
) -> list[FloatArray]:
    """Repeated integrals of orders ``1 .. order`` at ``times[:-1]``, from one pass.

    Relative to ``origin`` (== ``times[-1]``); validated inputs.
    """
    n_in = uu.shape[0]
    # knots used: k_lo .. k_hi (intervals k_lo..k_hi-1 fully accumulated)
    an = _anchor(tu, uu, times, hold)
    h, slope, local, s, uq, mq = an.h, an.slope, an.local, an.s, an.uq, an.mq
    u0 = an.uk[:, :-1]
    # per-interval increments of the integral states (exact polynomial pieces)
    c = np.zeros((4, n_in, an.tk.size))  # c[j] = j-th integral at each knot (c[0] unused)
    inc1 = u0 * h + slope * h**2 / 2
    c[1, :, 1:] = np.cumsum(inc1, axis=1)
    if order >= 2:
        inc2 = c[1, :, :-1] * h + u0 * h**2 / 2 + slope * h**3 / 6
        c[2, :, 1:] = np.cumsum(inc2, axis=1)
    if order >= 3:
        inc3 = c[2, :, :-1] * h + c[1, :, :-1] * h**2 / 2 + u0 * h**3 / 6 + slope * h**4 / 24
        c[3, :, 1:] = np.cumsum(inc3, axis=1)
    # evaluate at every time (only the orders needed); before the first control sample
    # u = 0 and all integrals (anchored at t_u[0]) vanish
    before = an.before
    p1 = np.where(before, 0.0, c[1][:, local] + uq * s + mq * s**2 / 2)
    dt = times[:-1] - origin
    out = [np.ascontiguousarray(p1[:, :-1] - p1[:, -1:])]
    if order == 1:
        return out
    p2 = np.where(
        before, 0.0, c[2][:, local] + c[1][:, local] * s + uq * s**2 / 2 + mq * s**3 / 6
    )
    out.append(np.ascontiguousarray(p2[:, :-1] - p2[:, -1:] - p1[:, -1:] * dt))
    if order == 2:
        return out
    p3 = np.where(
        before,
        0.0,
        c[3][:, local]
        + c[2][:, local] * s
        + c[1][:, local] * s**2 / 2
        + uq * s**3 / 6
        + mq * s**4 / 24,
    )
    out.append(
        np.ascontiguousarray(p3[:, :-1] - p3[:, -1:] - p2[:, -1:] * dt - p1[:, -1:] * dt**2 / 2)
    )
    return out


# --------------------------------------------------------- exponential filtering (stable)


def _expn(n: int, x: FloatArray) -> FloatArray:
    """``E_n(x) = (-1)^n (e^{-x} - sum_{k<n} (-x)^k / k!)``, computed stably (x >= 0).

    ``E_0 = e^{-x}``, ``E_1 = 1 - e^{-x}``, ``E_2 = x - 1 + e^{-x}``, ... with
    ``E_n' = E_{n-1}``; all are non-negative and ``E_n(x) ~ x^n / n!`` for small ``x``.
    """
    x = np.asarray(x, dtype=np.float64)
    if n == 0:
        return np.exp(-x)
    if n == 1:
        return -np.expm1(-x)
    if x.size == 1:  # one time constant on a uniform grid: scalar arithmetic, no masks
        return np.full(x.shape, _expn_scalar(n, float(x.reshape(-1)[0])))
    small = x < 0.5
    out = np.empty_like(x)
    # direct formula where it is well conditioned
    xl = x[~small]
    if xl.size:
        acc = np.exp(-xl)
        term = np.ones_like(xl)
        for k in range(n):
            acc = acc - term
            term = term * (-xl) / (k + 1)
        out[~small] = (-1.0) ** n * acc
    xs = x[small]
    if xs.size:
        # series: sum_{k>=n} (-1)^{k-n} x^k / k!
        term = xs**n / float(np.prod(np.arange(1, n + 1)))
        acc = term.copy()
        for k in range(n + 1, n + 25):
            term = -term * xs / k
            acc = acc + term
        out[small] = acc
    return out


_scan_c: Callable[[object, int, float], None] | None
try:  # the compiled recursion of _first_order_scan (optional, same numbers to ~1e-15)
    from evrctl.identification._streamcore import first_order_scan as _scan_c
except ImportError:  # pragma: no cover - no C compiler at install time
    _scan_c = None


def _expn_scalar(n: int, x: float) -> float:
    """:func:`_expn` of one value (``n >= 2``), by the same two formulas."""
    if x >= 0.5:
        acc, term = math.exp(-x), 1.0
        for k in range(n):
            acc = acc - term
            term = term * (-x) / (k + 1)
        return float((-1.0) ** n * acc)
    term = x**n / float(math.factorial(n))
    acc = term
    for k in range(n + 1, n + 25):
        term = -term * x / k
        acc = acc + term
    return acc


def exponential_filter(
    t_u: ArrayLike, u: ArrayLike, taus: ArrayLike, *, hold: Hold = "zoh"
) -> FloatArray:
    """State of the unit-DC-gain first-order filters ``tau y' = u - y`` at the control knots.

    ``y_k(t) = (f_k * u)(t)`` with ``f_k(t) = exp(-t/tau_k)/tau_k`` and zero initial
    state at ``t_u[0]``, computed by the exact discretisation of the held command
    (on uniform grids a doubling prefix scan of the recursion ``z_k = a z_{k-1} + r_k``,
    ``log2 M`` vectorised passes, equal to ``scipy.signal.lfilter`` to ~1e-15 without
    importing ``scipy.signal``, which costs ~0.5 s; a vectorised recursion otherwise).

    Returns
    -------
    ndarray, shape (n_in, n_tau, M)

    Examples
    --------
    >>> import numpy as np
    >>> y = exponential_filter(np.arange(4.0), np.ones(4), [1.0])
    >>> np.allclose(y[0, 0], 1 - np.exp(-np.arange(4.0)))
    True
    """
    check_hold(hold)
    tu, uu = validate_samples(t_u, u, t_name="t_u", x_name="u")
    tau = np.atleast_1d(real_array(taus, "taus"))
    if tau.ndim != 1 or not (np.isfinite(tau).all() and (tau > 0).all()):
        raise ArgumentError("taus", None, "time constants must be finite and positive")
    return _exp_filter_knots(tu, uu, tau, hold)


def _first_order_scan(r: FloatArray, a: float) -> FloatArray:
    """``z_k = a z_{k-1} + r_k`` along the last axis from rest, in place on ``r``.

    With the compiled core (:mod:`evrctl.identification._streamcore`, built by ``pip
    install`` where a C compiler exists) the recursion itself, O(M): about 4x faster
    than the fallback, a doubling prefix scan (``log2 M`` vectorised passes: after the
    pass with shift ``s``, ``z_k`` holds ``sum_{j<2s} a^j r_{k-j}``; each pass adds
    ``a^s`` times the block before it). Both equal
    ``scipy.signal.lfilter([1], [1, -a], r)`` to ~1e-15 without importing
    ``scipy.signal`` (~0.5 s).
    """
    if _scan_c is not None and r.dtype == np.float64 and r.flags.c_contiguous and r.size:
        _scan_c(r, r.shape[-1], float(a))
        return r
    shift, a_pow = 1, a
    while shift < r.shape[-1]:
        r[..., shift:] += a_pow * r[..., :-shift]
        shift *= 2
        a_pow *= a_pow
    return r


class _FilterGrid(NamedTuple):
    """The ``tau``-independent part of :func:`_exp_filter_knots` for one command record."""

    h: FloatArray  # (m-1,) steps
    uniform: bool
    slope: FloatArray  # (n_in, m-1) command slope per interval (zeros for zoh)


def _filter_grid(tu: FloatArray, uu: FloatArray, hold: str) -> _FilterGrid:
    """Steps, uniformity and slopes of a validated record (reuse it across ``tau``)."""
    h = np.diff(tu)
    uniform = tu.size > 1 and bool(np.all(np.abs(h - h.mean()) <= _UNIFORM_RTOL * h.mean()))
    if hold == "linear":
        slope = np.diff(uu, axis=1) / h  # (n_in, m-1)
    else:
        slope = np.zeros((uu.shape[0], max(tu.size - 1, 0)))
    return _FilterGrid(h, uniform, slope)


def _exp_filter_knots(
    tu: FloatArray, uu: FloatArray, tau: FloatArray, hold: str, grid: _FilterGrid | None = None
) -> FloatArray:
    """Filter states at the knots; ``grid`` from :func:`_filter_grid` skips its recomputation."""
    n_in, m = uu.shape
    nt = tau.size
    y = np.zeros((n_in, nt, m))
    if m < 2:
        return y
    h, uniform, slope = _filter_grid(tu, uu, hold) if grid is None else grid
    if uniform:
        hm = float(h.mean())
        x = hm / tau  # (nt,)
        a = np.exp(-x)
        e1 = _expn(1, x)
        e2 = _expn(2, x) if hold != "zoh" else None  # a zero-order hold has no slopes
        for i in range(nt):
            r = uu[:, :-1] * e1[i]
            if e2 is not None:
                r += slope * (tau[i] * e2[i])
            y[:, i, 1:] = _first_order_scan(r, float(a[i]))
        return y
    x = h[np.newaxis, :] / tau[:, np.newaxis]  # (nt, m-1)
    a = np.exp(-x)
    e1 = _expn(1, x)
    e2 = _expn(2, x)
    r = uu[:, np.newaxis, :-1] * e1[np.newaxis] + slope[:, np.newaxis, :] * (
        tau[:, np.newaxis] * e2
    )[np.newaxis]
    state = np.zeros((n_in, nt))
    for k in range(m - 1):
        state = a[:, k] * state + r[:, :, k]
        y[:, :, k + 1] = state
    return y


def _exp_integrals(
    tu: FloatArray,
    uu: FloatArray,
    tau: FloatArray,
    yk: FloatArray,
    times: FloatArray,
    origin: float,
    hold: str,
) -> FloatArray:
    """``∬_{origin} (f * u)`` at ``times`` for every (input, tau); shape (n_in, nt, N)."""
    n_in = uu.shape[0]
    nt = tau.size
    allt = np.append(times, origin)
    an = _anchor(tu, uu, allt, hold)
    tk, uk, h, local, s = an.tk, an.uk, an.h, an.local, an.s
    yy = yk[:, :, an.k_lo : an.k_lo + tk.size]
    tcol = tau[:, np.newaxis]

    def pieces(
        y0: FloatArray, u0: FloatArray, m0: FloatArray, s: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        # y(s) = y0 E0 + u0 E1 + m0 tau E2  =>  integrals over [0, s]
        x = s[np.newaxis, :] / tcol  # (nt, L)
        e1, e2, e3, e4 = (_expn(n, x) for n in (1, 2, 3, 4))
        t1, t2, t3 = tcol, tcol**2, tcol**3
        y1 = y0 * (t1 * e1) + u0[:, np.newaxis, :] * (t1 * e2) + m0[:, np.newaxis, :] * (t2 * e3)
        y2 = y0 * (t2 * e2) + u0[:, np.newaxis, :] * (t2 * e3) + m0[:, np.newaxis, :] * (t3 * e4)
        return y1, y2

    c1 = np.zeros((n_in, nt, tk.size))
    c2 = np.zeros((n_in, nt, tk.size))
    if h.size:
        y1, y2 = pieces(yy[:, :, :-1], uk[:, :-1], an.slope, h)
        c1[:, :, 1:] = np.cumsum(y1, axis=2)
        c2[:, :, 1:] = np.cumsum(c1[:, :, :-1] * h + y2, axis=2)
    before = an.before
    y0 = np.where(before, 0.0, yy[:, :, local])
    q1, q2 = pieces(y0, an.uq, an.mq, s)
    p1 = c1[:, :, local] + q1
    p2 = c2[:, :, local] + c1[:, :, local] * s + q2
    p1 = np.where(before, 0.0, p1)
    p2 = np.where(before, 0.0, p2)
    dt = allt[:-1] - origin
    return np.ascontiguousarray(p2[:, :, :-1] - p2[:, :, -1:] - p1[:, :, -1:] * dt)


def basis_filtered_double_integral(
    t_u: ArrayLike,
    u: ArrayLike,
    basis: ExponentialBasis | FIRBasis,
    t_query: ArrayLike,
    *,
    t0: float | None = None,
    hold: Hold = "zoh",
    history: bool = True,
) -> FloatArray:
    """Regressors ``∬_{t0} (f_k * u_j)`` of eqs. 16 (sliding-window fit), 23 (jumper).

    For an :class:`~evrctl.models.ExponentialBasis` each element is a unit-DC-gain
    first-order filter, integrated exactly for the held command by a first-order recursion
    (O(N) per basis function, no convolution matrix); a finite horizon ``H`` is handled
    exactly through ``f_H * u = (f * u - e^{-H/τ} (f * u)(· - H)) / (1 - e^{-H/τ})``.
    For an :class:`~evrctl.models.FIRBasis` element ``k`` is the input delayed by
    ``k dt``.

    Parameters
    ----------
    t_u, u : array_like
        Control samples; ``u`` shape ``(M,)`` or ``(n_in, M)``.
    basis : ExponentialBasis or FIRBasis
        Impulse-response basis.
    t_query : array_like, shape (N,)
        Evaluation times (camera frames).
    t0 : float, optional
        Origin of the double integral (default ``min(t_query)``).
    hold : {"zoh", "linear"}
        Inter-sample behaviour of ``u``.
    history : bool
        If True (default) the filters see the whole command record from ``t_u[0]`` (the
        actuator was at rest before the log started), so the actuator state at ``t0`` is
        accounted for. If False the command is taken as zero before ``t0`` — the paper's
        ``G * ∬_{t0} u`` with zero actuator history.

    Returns
    -------
    ndarray, shape (n_in, n_basis, N)

    Examples
    --------
    >>> import numpy as np
    >>> from evrctl.models import ExponentialBasis
    >>> t_u = np.arange(0, 5, 1e-3); u = np.ones_like(t_u)
    >>> r = basis_filtered_double_integral(t_u, u, ExponentialBasis([1e-6]), [4.0], t0=0.0)
    >>> bool(np.isclose(r[0, 0, 0], 8.0, rtol=1e-5))   # tiny lag: ≈ t^2 / 2
    True
    """
    check_hold(hold)
    tu, uu = validate_samples(t_u, u, t_name="t_u", x_name="u")
    tq, origin = _query_times(t_query, t0)
    if not history:
        # zero command before the origin: cut the record there
        k = int(np.searchsorted(tu, origin, side="right")) - 1
        if k >= 0:
            if hold == "linear" and k + 1 < tu.size and tu[k] < origin:
                w = (origin - tu[k]) / (tu[k + 1] - tu[k])
                u_at = uu[:, k] * (1 - w) + uu[:, k + 1] * w
            else:
                u_at = uu[:, k]
            keep = tu > origin
            tu = np.concatenate([[origin], tu[keep]])
            uu = np.concatenate([u_at[:, np.newaxis], uu[:, keep]], axis=1)
    if hasattr(basis, "lags"):
        lags = np.asarray(basis.lags, dtype=np.float64)
        out = np.empty((uu.shape[0], lags.size, tq.size))
        for i, lag in enumerate(lags):
            out[:, i, :] = _poly_integrals_upto(
                tu + lag, uu, np.append(tq, origin), origin, hold, 2
            )[-1]
        return out
    if not hasattr(basis, "taus"):
        raise ArgumentTypeError(
            "basis", f"basis must be an ExponentialBasis or FIRBasis, got {type(basis).__name__}"
        )
    tau = np.asarray(basis.taus, dtype=np.float64)
    yk = _exp_filter_knots(tu, uu, tau, hold)
    full = _exp_integrals(tu, uu, tau, yk, tq, origin, hold)
    horizon = basis.horizon
    if horizon is None or not np.isfinite(horizon):
        return full
    hz = float(horizon)
    decay = np.exp(-hz / tau)[np.newaxis, :, np.newaxis]
    shifted = _exp_integrals(tu + hz, uu, tau, yk, tq, origin, hold)
    return np.ascontiguousarray((full - decay * shifted) / (1.0 - decay))
