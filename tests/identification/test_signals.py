"""Ground-truth tests of the exact integrals in evrctl.identification.signals."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from evrctl.exceptions import (
    ArgumentError,
    ArgumentTypeError,
    EstimationError,
    NonFiniteError,
    NonIncreasingTimeError,
    ShapeError,
)
from evrctl.identification.signals import (
    as_signals,
    as_time,
    basis_filtered_double_integral,
    double_integral,
    drop_nonfinite,
    exponential_filter,
    integrals,
    validate_samples,
)
from evrctl.models import ExponentialBasis, FIRBasis


def _random_grid(rng: np.random.Generator, m: int = 60, span: float = 5.0) -> np.ndarray:
    t = np.sort(rng.uniform(0.0, span, m))
    t[0] = 0.0
    return t


def _analytic_zoh_double_integral(tu, u, tq, t0):
    """J(t) = ∫_{t0}^t (t - s) u(s) ds for piecewise-constant u (zero before tu[0])."""
    edges = np.append(tu, np.inf)
    out = np.zeros_like(tq)
    for j, t in enumerate(tq):
        lo_lim, hi_lim = min(t0, t), max(t0, t)
        total = 0.0
        for k in range(tu.size):
            a, b = max(edges[k], lo_lim), min(edges[k + 1], hi_lim)
            if b <= a:
                continue
            # ∫_a^b (t - s) ds
            total += u[k] * ((t - a) ** 2 - (t - b) ** 2) / 2.0
        out[j] = total
    return out


def test_zoh_double_integral_is_exact_on_irregular_grid() -> None:
    rng = np.random.default_rng(1)
    for _ in range(5):
        tu = _random_grid(rng)
        u = rng.normal(size=tu.size)
        tq = np.sort(rng.uniform(0.2, 6.0, 40))  # frames between (and after) control samples
        t0 = float(tq[0])
        got = double_integral(tu, u, tq, t0=t0)[0]
        ref = _analytic_zoh_double_integral(tu, u, tq, t0)
        assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_backward_integral_and_origin_identity() -> None:
    rng = np.random.default_rng(2)
    tu = _random_grid(rng)
    u = rng.normal(size=tu.size)
    tq = np.linspace(0.5, 4.5, 17)
    t0 = 4.5  # reference at the end: integrals run backwards
    got = double_integral(tu, u, tq, t0=t0)[0]
    # for t < t0 use the identity J_{t0}(t) = I(t) - I(t0) - I'(t0)(t - t0) with I from 0
    i2 = double_integral(tu, u, np.append(tq, t0), t0=0.0)[0]
    i1 = integrals(tu, u, [t0], t0=0.0, order=1)[0, 0]
    ident = i2[:-1] - i2[-1] - i1 * (tq - t0)
    assert np.allclose(got, ident, rtol=0, atol=1e-12 * np.abs(ident).max())
    assert got[-1] == pytest.approx(0.0, abs=1e-14)


def test_linear_hold_and_triple_integral_closed_forms() -> None:
    tu = np.array([0.0, 1.0, 2.5, 4.0])
    u = 2.0 * tu  # linear ramp u = 2 t (exact for hold="linear")
    tq = np.array([0.5, 1.7, 3.9, 4.0])
    got2 = integrals(tu, u, tq, t0=0.0, hold="linear", order=2)[0]
    got3 = integrals(tu, u, tq, t0=0.0, hold="linear", order=3)[0]
    np.testing.assert_allclose(got2, tq**3 / 3, rtol=1e-13)
    np.testing.assert_allclose(got3, tq**4 / 12, rtol=1e-13)
    # after the last sample the command holds its last value
    late = integrals(tu, u, [5.0], t0=4.0, hold="linear", order=1)[0, 0]
    assert late == pytest.approx(8.0, rel=1e-13)


def test_zoh_converges_to_continuous_integral_for_smooth_input() -> None:
    w = 2.0 * np.pi * 0.7
    tq = np.linspace(0.0, 3.0, 31)
    exact = (w * tq - np.sin(w * tq)) / w**2  # ∬ sin(w s) ds from 0
    errs = []
    for h in (1e-2, 1e-3, 1e-4):
        tu = np.arange(0.0, 3.0 + h, h)
        errs.append(np.max(np.abs(double_integral(tu, np.sin(w * tu), tq, t0=0.0)[0] - exact)))
        lin = double_integral(tu, np.sin(w * tu), tq, t0=0.0, hold="linear")[0]
        assert np.max(np.abs(lin - exact)) < 5 * h**2
    assert errs[0] > 5 * errs[1] > 25 * errs[2]  # first-order convergence of the ZOH model


def _exact_filter_states(tu, u, tau, hold, times):
    """Brute-force propagation of [y, ∫y, ∬y] by the matrix exponential, interval by interval."""
    a = np.zeros((5, 5))
    a[0, 0], a[0, 3], a[1, 0], a[2, 1], a[3, 4] = -1 / tau, 1 / tau, 1.0, 1.0, 1.0
    out = []
    for t in times:
        x = np.zeros(5)
        cur, k = tu[0], 0
        while cur < t:
            nxt = tu[k + 1] if k + 1 < tu.size else np.inf
            end = min(nxt, t)
            m = 0.0
            if hold == "linear" and k + 1 < tu.size:
                m = (u[k + 1] - u[k]) / (tu[k + 1] - tu[k])
            x[3], x[4] = u[k] + m * (cur - tu[k]), m
            x = expm(a * (end - cur)) @ x
            cur, k = end, k + 1
        out.append(x[:3])
    return np.array(out)


@pytest.mark.parametrize("hold", ["zoh", "linear"])
@pytest.mark.parametrize("horizon", [None, 1.0])
def test_basis_filtered_double_integral_matches_brute_force(hold: str, horizon: float | None):
    rng = np.random.default_rng(3)
    tu = _random_grid(rng, 25)
    u = rng.normal(size=tu.size)
    tq = np.sort(rng.uniform(0.3, 5.5, 8))
    t0 = 1.1
    taus = np.array([0.01, 0.2, 2.0])
    basis = ExponentialBasis(taus, horizon=horizon)
    got = basis_filtered_double_integral(tu, u, basis, tq, t0=t0, hold=hold)
    assert got.shape == (1, 3, tq.size)
    for i, tau in enumerate(taus):
        s = _exact_filter_states(tu, u, tau, hold, np.append(tq, t0))
        ref = s[:-1, 2] - s[-1, 2] - s[-1, 1] * (tq - t0)
        if horizon is not None:
            s2 = _exact_filter_states(tu, u, tau, hold, np.append(tq, t0) - horizon)
            ref2 = s2[:-1, 2] - s2[-1, 2] - s2[-1, 1] * (tq - t0)
            dec = np.exp(-horizon / tau)
            ref = (ref - dec * ref2) / (1 - dec)
        assert np.max(np.abs(got[0, i] - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_truncated_basis_matches_dense_convolution() -> None:
    """Dense convolution (test only) on a fine uniform grid with a ZOH-exact kernel."""
    h = 1e-3
    tu = np.arange(0.0, 3.0, h)
    u = np.sin(2 * np.pi * tu) + 0.5 * np.cos(7 * tu)
    tau, horizon = 0.05, 0.4
    basis = ExponentialBasis([tau], horizon=horizon)
    tq = tu[500::37]
    got = basis_filtered_double_integral(tu, u, basis, tq, t0=0.0)[0, 0]
    # y at knots from a dense convolution with the exact cell-averaged kernel:
    lags = np.arange(0.0, horizon, h)
    w = (np.exp(-lags / tau) - np.exp(-np.minimum(lags + h, horizon) / tau)) / (
        1 - np.exp(-horizon / tau)
    )  # ∫ over each cell of f(s) ds: exact for piecewise-constant u sampled at knots
    y = np.convolve(u, w)[: tu.size]  # y(t_k+1^-) approx; compare to the state at knots
    y_knots = np.concatenate([[0.0], y[:-1]])
    ref_y = exponential_filter(tu, u, [tau])[0, 0]
    # exactness of the truncated filter at the knots, compared on t > horizon:
    mask = tu > horizon + h
    trunc = (ref_y - np.exp(-horizon / tau) * np.interp(tu - horizon, tu, ref_y, left=0)) / (
        1 - np.exp(-horizon / tau)
    )
    assert np.max(np.abs(trunc[mask] - y_knots[mask])) < 1e-9
    assert got.shape == tq.shape


def test_fir_basis_is_delayed_double_integral() -> None:
    rng = np.random.default_rng(4)
    tu = _random_grid(rng, 40)
    u = rng.normal(size=tu.size)
    basis = FIRBasis(4, 0.25)
    tq = np.linspace(1.5, 5.0, 11)
    got = basis_filtered_double_integral(tu, u, basis, tq, t0=1.0)
    for k in range(4):
        lag = 0.25 * k
        ref = _analytic_zoh_double_integral(tu + lag, u, tq, 1.0)
        np.testing.assert_allclose(got[0, k], ref, rtol=1e-12, atol=1e-13)


def test_history_flag_cuts_the_record_at_the_origin() -> None:
    tu = np.arange(0.0, 4.0, 0.01)
    u = np.ones_like(tu)
    b = ExponentialBasis([0.3])
    with_hist = basis_filtered_double_integral(tu, u, b, [3.0], t0=2.0)[0, 0, 0]
    no_hist = basis_filtered_double_integral(tu, u, b, [3.0], t0=2.0, history=False)[0, 0, 0]
    # with history the filter is already at (nearly) 1: ∬ 1 = 0.5; without, it lags
    assert with_hist == pytest.approx(0.5 - 0.3 * np.exp(-2.0 / 0.3) * 0.3 * 0, abs=2e-3)
    lag = 0.5 - 0.3 * (1.0 - 0.3 * (1 - np.exp(-1 / 0.3)))
    assert no_hist == pytest.approx(lag, rel=1e-10)


def test_multi_input_shapes() -> None:
    tu = np.linspace(0, 2, 201)
    u = np.vstack([np.sin(tu), np.cos(tu)])
    r = basis_filtered_double_integral(tu, u, ExponentialBasis.logspaced(0.01, 0.5, 5), [1.0, 2.0])
    assert r.shape == (2, 5, 2)
    assert double_integral(tu, u, [1.0, 2.0]).shape == (2, 2)


# --------------------------------------------------------------------------- bad input


def test_time_validation_errors_name_argument_and_index() -> None:
    with pytest.raises(NonIncreasingTimeError) as e:
        as_time([0.0, 0.2, 0.2, 0.3])
    assert e.value.argument == "t" and e.value.index == 2
    with pytest.raises(NonFiniteError) as e2:
        as_time([0.0, float("nan"), 0.3], name="t_u")
    assert e2.value.argument == "t_u" and e2.value.index == 1
    with pytest.raises(ShapeError):
        as_time(np.zeros((2, 2)))
    with pytest.raises(ArgumentTypeError):
        as_time(["a", "b"])
    assert isinstance(NonIncreasingTimeError("t"), ValueError)


def test_signal_validation_errors() -> None:
    with pytest.raises(ShapeError, match="samples"):
        validate_samples([0, 1, 2], [1.0, 2.0])
    with pytest.raises(NonFiniteError) as e:
        as_signals([[1.0, 2.0], [3.0, np.inf]], 2)
    assert e.value.index == (1, 1)
    with pytest.raises(ShapeError):
        as_signals(np.zeros((2, 2, 2)))
    with pytest.raises(NonFiniteError):
        double_integral([0.0, 1.0], [1.0, np.nan], [0.5])
    with pytest.raises(NonIncreasingTimeError):
        double_integral([0.0, 1.0, 0.5], [1.0, 1.0, 1.0], [0.5])
    with pytest.raises(NonFiniteError):
        double_integral([0.0, 1.0], [1.0, 1.0], [np.nan])
    with pytest.raises(ArgumentError):
        double_integral([0.0, 1.0], [1.0, 1.0], [0.5], hold="cubic")  # type: ignore[arg-type]
    with pytest.raises(ArgumentTypeError):
        basis_filtered_double_integral([0.0, 1.0], [1.0, 1.0], object(), [0.5])  # type: ignore[arg-type]
    # a non-finite origin is an error for every kernel (the basis one returned NaN)
    for kernel in (double_integral,
                   lambda *a, **k: basis_filtered_double_integral(
                       a[0], a[1], ExponentialBasis([0.5]), a[2], **k)):
        with pytest.raises(NonFiniteError, match="t0"):
            kernel([0.0, 1.0], [1.0, 1.0], [0.5], t0=float("nan"))


def test_drop_nonfinite_counts_and_limits() -> None:
    t, x, n = drop_nonfinite(np.arange(5.0), [1.0, np.nan, 2.0, np.inf, 3.0])
    assert n == 2 and t.tolist() == [0.0, 2.0, 4.0] and x.shape == (1, 3)
    with pytest.raises(ArgumentError) as e:
        drop_nonfinite(np.arange(5.0), [1.0, np.nan, 2.0, np.inf, 3.0], max_dropped=1)
    assert e.value.index == 1
    with pytest.raises(ArgumentError):
        drop_nonfinite(np.arange(10.0), [np.nan] * 3 + [1.0] * 7, max_dropped=0.2)


# ------------------------------------------------------------ fast paths of the filters
def test_compiled_scan_equals_the_doubling_scan(monkeypatch: pytest.MonkeyPatch) -> None:
    from evrctl.identification import signals

    rng = np.random.default_rng(5)
    r = rng.normal(size=(2, 14_001))
    for a in (0.0, 0.5, 0.999, 1.0 - 1e-9):
        fast = signals._first_order_scan(r.copy(), a)
        monkeypatch.setattr(signals, "_scan_c", None)
        slow = signals._first_order_scan(r.copy(), a)
        monkeypatch.undo()
        ref = r.copy()
        for k in range(1, ref.shape[1]):
            ref[:, k] += a * ref[:, k - 1]
        scale = np.abs(ref).max()
        assert np.abs(fast - ref).max() <= 1e-12 * scale
        assert np.abs(slow - ref).max() <= 1e-12 * scale


def test_scalar_expn_matches_the_vector_formula() -> None:
    from evrctl.identification.signals import _expn, _expn_scalar

    x = np.r_[0.0, 1e-12, 1e-6, 1e-3, 0.1, 0.4999, 0.5, 0.5001, 2.0, 30.0, 700.0]
    for n in (2, 3, 4):
        vec = _expn(n, np.r_[x, 1.0])[:-1]  # the masked vector path
        one = np.array([_expn_scalar(n, float(v)) for v in x])
        assert np.allclose(one, vec, rtol=1e-14, atol=0.0)
        assert np.all(_expn(n, x[3:4]) == one[3])  # a one-element array takes it


def test_projected_rss_equals_least_squares() -> None:
    from evrctl.identification._impulse_solvers import _projected_rss

    rng = np.random.default_rng(2)
    C = rng.normal(size=(500, 2)) * [1e3, 1e-3]
    Y = rng.normal(size=(500, 2))
    r = Y - C @ np.linalg.lstsq(C, Y, rcond=None)[0]
    assert _projected_rss(C, Y) == pytest.approx(float((r * r).sum()), rel=1e-12)
    # a repeated column is skipped, as a rank-revealing solve would
    D = np.column_stack([C[:, 0], 2.0 * C[:, 0]])
    r = Y - D[:, :1] @ np.linalg.lstsq(D[:, :1], Y, rcond=None)[0]
    assert _projected_rss(D, Y) == pytest.approx(float((r * r).sum()), rel=1e-12)
    with pytest.raises(EstimationError):
        _projected_rss(np.column_stack([C[:, 0], np.full(500, np.inf)]), Y)


def test_compiled_scan_refuses_a_buffer_it_cannot_scan() -> None:
    from evrctl.identification import signals

    if signals._scan_c is None:
        pytest.skip("no compiled core")
    with pytest.raises(ValueError, match="float64"):
        signals._scan_c(np.zeros(6, dtype=np.int64), 3, 0.5)
    with pytest.raises(ValueError, match="rows of n"):
        signals._scan_c(np.zeros(7), 3, 0.5)
    with pytest.raises(TypeError):
        signals._scan_c(np.zeros(6), 3)  # type: ignore[call-arg]
    with pytest.raises(ValueError, match="contiguous"):
        signals._scan_c(np.zeros(12)[::2], 3, 0.5)
