"""Numerical core of :func:`evrctl.identification.impulse.fit_impulse_response` (private).

Two solvers for eq. 23 (jumper identification) / 16 (sliding-window actuator fit) of the paper:

* :func:`first_order_fit` — the first-order lag ``G/d = c exp(-t/tau)/tau`` by variable
  projection: for a fixed ``tau`` the problem is linear least squares, ``tau`` is found
  by a bounded scalar search on ``log tau``.
* :func:`basis_fit` — any basis, non-negative coefficients by a QP through ``qpsolvers``,
  optional kernel ("stable spline") regularisation with hyperparameters by marginal
  likelihood.

Regressor of the lag, computed from cached pieces
---------------------------------------------------
For ``y = f_tau * u`` (``tau y' + y = u``) the exact identity

.. math::

    \\iint_{t_0} y = \\iint_{t_0} u - \\tau \\int_{t_0} u + \\tau^2 y(t)
                     + \\left[\\tau y(t_0)(t - t_0) - \\tau^2 y(t_0)\\right]

holds for any command; the bracket lies in the span of the offset and velocity
columns. The double and single integrals are computed once (exactly, by
:func:`~evrctl.identification.signals.integrals`); only the filter state ``y`` changes
with ``tau`` — one O(M) :func:`~evrctl.identification.signals.exponential_filter` per
evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from evrctl.exceptions import ArgumentError, EstimationError
from evrctl.identification.signals import (
    _anchor,
    _exp_filter_knots,
    _filter_grid,
    _poly_integrals_upto,
    basis_filtered_double_integral,
    exponential_filter,
)

__all__ = ["BasisSolution", "FirstOrderSolution", "basis_fit", "first_order_fit"]

FloatArray = NDArray[np.float64]


# ------------------------------------------------------------------------- first order


class _LagRegressors:
    """Cache of the ``tau``-independent pieces of the first-order regressors."""

    def __init__(
        self,
        t_u: FloatArray,
        u: FloatArray,
        t: FloatArray,
        t0: float,
        hold: str,
    ) -> None:
        self.t_u = t_u
        self.u = u
        self.t = t
        self.t0 = t0
        self.hold = hold
        self.grid = _filter_grid(t_u, u, hold)  # steps/slopes, reused by every filtered()
        # ∫ and ∬ of u from t0 at the frames, from one pass (inputs validated by the caller)
        self.j1, self.j2 = _poly_integrals_upto(t_u, u, np.append(t, t0), t0, hold, 2)
        # each frame inside its control interval (knot k, offset s, command, slope)
        an = _anchor(t_u, u, t, hold)
        self.before = an.before
        self.k = an.k_lo + an.local
        self.s, self.u_k, self.m_k = an.s, an.uq, an.mq
        self.dt = t - t0

    def filtered(self, tau: float) -> FloatArray:
        """``(f_tau * u)(t)`` at the frame times, exact for the held command; (n_in, N)."""
        # inputs were validated once by the caller: use the filter core directly
        yk = _exp_filter_knots(self.t_u, self.u, np.array([tau]), self.hold, self.grid)[:, 0, :]
        e = np.exp(-self.s / tau)
        e1 = -np.expm1(-self.s / tau)
        y = yk[:, self.k] * e + self.u_k * e1 + self.m_k * (self.s - tau * e1)
        return np.where(self.before, 0.0, y)

    def filtered_many(self, taus: FloatArray) -> FloatArray:
        """:meth:`filtered` for several time constants at once; (n_in, n_tau, N)."""
        yk = exponential_filter(self.t_u, self.u, taus, hold=self.hold)  # type: ignore[arg-type]
        tc = taus[:, None]
        e = np.exp(-self.s[None, :] / tc)
        e1 = -np.expm1(-self.s[None, :] / tc)
        y = (
            yk[:, :, self.k] * e
            + self.u_k[:, None, :] * e1
            + self.m_k[:, None, :] * (self.s[None, :] - tc * e1)
        )
        return np.where(self.before, 0.0, y)

    def columns_many(self, taus: FloatArray) -> FloatArray:
        """``∬_{t0}(f_tau * u)`` for several time constants; (n_in, n_tau, N)."""
        y = self.filtered_many(taus)
        y0 = y[:, :, :1]
        tc = taus[:, None]
        return (
            self.j2[:, None, :]
            - tc * self.j1[:, None, :]
            + tc**2 * (y - y0)
            + tc * y0 * self.dt[None, None, :]
        )

    def lag_columns(self, tau: float) -> FloatArray:
        """``∬_{t0}(f_tau * u)`` at the frame times, exactly; (n_in, N).

        ``t0`` must be the first frame time (``y(t0)`` is read from the first column).
        """
        y = self.filtered(tau)
        y0 = y[:, :1]
        return self.j2 - tau * self.j1 + tau**2 * (y - y0) + tau * y0 * self.dt

    def lag_derivative(self, tau: float) -> FloatArray:
        """``d/dtau`` of :meth:`lag_columns` (central difference on the filter only)."""
        h = 1e-5 * tau
        y = self.filtered(tau)
        dy = (self.filtered(tau + h) - self.filtered(tau - h)) / (2 * h)
        y0, dy0 = y[:, :1], dy[:, :1]
        return (
            -self.j1
            + 2 * tau * (y - y0)
            + tau**2 * (dy - dy0)
            + (y0 + tau * dy0) * self.dt
        )

    def state_column(self, tau: float) -> FloatArray:
        """Double integral of the lag's free response from ``t0``, over ``tau^2``.

        ``∬_{t0} exp(-(s - t0)/tau) / tau^2 = x - 1 + exp(-x)``, ``x = (t - t0)/tau``:
        the effect of an unknown actuator state at ``t0`` (it leaves ``X(t0)`` and
        ``Ẋ(t0)`` unchanged, so the offset and velocity estimates keep their meaning).
        """
        x = self.dt / tau
        return np.asarray(x + np.expm1(-x), dtype=np.float64)

    def state_derivative(self, tau: float) -> FloatArray:
        """``d/dtau`` of :meth:`state_column`."""
        x = self.dt / tau
        return np.asarray(-np.expm1(-x) * (-x / tau), dtype=np.float64)


@dataclass(frozen=True)
class FirstOrderSolution:
    """Raw first-order fit: parameters per output in the scale of ``1/d``."""

    tau: float
    theta: FloatArray  # (n_out, p) linear parameters
    names: tuple[str, ...]  # names of the p linear columns
    design: FloatArray  # (N_all, p) at the optimal tau
    fitted: FloatArray  # (n_out, N_all)
    cov: FloatArray  # (n_out*p + 1, n_out*p + 1) joint covariance, last = tau
    sigma: FloatArray  # (n_out,) residual std
    influence: FloatArray  # (n_out, n_loss, p + 1) d [theta, tau] / d phi (loss frames)
    evaluations: int
    status: str
    cost: float


def _poly_columns(dt: FloatArray, offset: bool, velocity: bool, gravity: bool) -> tuple[
    list[FloatArray], list[str]
]:
    cols: list[FloatArray] = []
    names: list[str] = []
    if offset:
        cols.append(np.ones_like(dt))
        names.append("offset")
    if velocity:
        cols.append(dt)
        names.append("velocity")
    if gravity:
        cols.append(-0.5 * dt**2)
        names.append("gravity")
    return cols, names


def _check_columns(norms: FloatArray) -> None:
    """:class:`EstimationError` unless every regressor column has a finite norm."""
    if not np.all(np.isfinite(norms)):
        raise EstimationError("the impulse-response regressors are not finite (time scale "
                              "or lag beyond the floating-point range)")


def _lstsq_scaled(A: FloatArray, Y: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Least squares with column equilibration; returns (theta (p, n_out), rss (n_out,)).

    Raises :class:`EstimationError` when the regressors are not finite (e.g. a lag far
    longer than the record underflows ``exp(-t/tau)`` ratios) or the solve fails.
    """
    norms = np.sqrt(np.einsum("ij,ij->j", A, A))
    _check_columns(norms)  # O(columns); Y (the frames) was validated finite
    norms[norms == 0] = 1.0
    As = A / norms
    try:
        q, r = np.linalg.qr(As)
        qy = q.T @ Y
        theta = (np.linalg.solve(r, qy) if np.all(np.abs(np.diag(r)) > 1e-13)
                 else np.linalg.lstsq(As, Y, rcond=None)[0]) / norms[:, None]
    except np.linalg.LinAlgError as exc:
        raise EstimationError(f"the impulse-response least squares failed: {exc}") from exc
    res = Y - A @ theta
    return theta, np.einsum("ij,ij->j", res, res)


def first_order_fit(
    t: FloatArray,
    phi: FloatArray,
    t_u: FloatArray,
    u: FloatArray,
    *,
    t0: float,
    loss: NDArray[np.bool_],
    offset: bool,
    velocity: bool,
    gravity: bool,
    initial_state: bool,
    tau_bounds: tuple[float, float],
    hold: str,
    n_grid: int = 9,
) -> FirstOrderSolution:
    """Variable-projection fit of the first-order model (see the module docstring).

    ``phi`` is ``(n_out, N)``; ``u`` (already offset by its mean) ``(n_in, M)``; ``loss``
    selects the frames entering the loss.
    """
    cache = _LagRegressors(t_u, u, t, t0, hold)
    n_in = u.shape[0]
    poly, pnames = _poly_columns(cache.dt, offset, velocity, gravity)
    gains = [f"gain[{j}]" for j in range(n_in)]
    names = tuple(pnames + gains + (["state"] if initial_state else []))
    Y = phi[:, loss].T
    tau, status, n_eval = _search_tau(cache, poly, initial_state, Y, loss, tau_bounds, n_grid)
    A_all = np.stack(poly + _lag_varying(cache, tau, initial_state), axis=1)
    A = A_all[loss]
    theta, rss = _lstsq_scaled(A, Y)  # (p, n_out)
    fitted = (A_all @ theta).T
    sigma = _residual_sigma(Y, rss, A.shape[0], A.shape[1])
    dA = _lag_design_derivative(cache, A_all, len(poly), n_in, tau, initial_state)[loss]
    jac = _joint_jacobian(A, dA, theta, sigma)
    _check_finite_fit(jac, theta, tau)
    cov, influence = _joint_covariance(jac, A, dA, theta)
    return FirstOrderSolution(
        tau=tau,
        theta=np.ascontiguousarray(theta.T),
        names=names,
        design=A_all,
        fitted=fitted,
        cov=cov,
        sigma=sigma,
        influence=influence,
        evaluations=n_eval,
        status=status,
        cost=float(rss.sum()),
    )


def _lag_varying(cache: _LagRegressors, tau: float, initial_state: bool) -> list[FloatArray]:
    """The ``tau``-dependent columns: one lag column per input, then the state column."""
    cols = list(cache.lag_columns(tau))
    if initial_state:
        cols.append(cache.state_column(tau))
    return cols


def _search_tau(
    cache: _LagRegressors,
    poly: list[FloatArray],
    initial_state: bool,
    Y: FloatArray,
    loss: NDArray[np.bool_],
    tau_bounds: tuple[float, float],
    n_grid: int,
) -> tuple[float, str, int]:
    """Best ``tau`` of the projected cost: grid on ``log tau``, then a bounded search.

    Returns ``(tau, status, cost evaluations)``.
    """
    from scipy.optimize import minimize_scalar

    n_eval = 0
    # Variable projection with the tau-independent columns (offset, velocity, gravity)
    # projected out once: each cost evaluation solves only for the lag's columns.
    if poly:
        P = np.stack(poly, axis=1)[loss]
        Qp, _ = np.linalg.qr(P / np.sqrt(np.einsum("ij,ij->j", P, P)))
        Yp = Y - Qp @ (Qp.T @ Y)
    else:
        Qp, Yp = None, Y

    def cost(log_tau: float) -> float:
        nonlocal n_eval
        n_eval += 1
        C = np.stack(_lag_varying(cache, float(np.exp(log_tau)), initial_state), axis=1)[loss]
        if Qp is not None:
            C = C - Qp @ (Qp.T @ C)
        return _projected_rss(C, Yp)

    lo, hi = np.log(tau_bounds[0]), np.log(tau_bounds[1])
    grid = np.linspace(lo, hi, n_grid)
    costs = np.array([cost(g) for g in grid])
    i = int(np.argmin(costs))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, n_grid - 1)]
    # log-tau to 1e-5 (tau to 1e-5 relative; its 1-sigma is ~1 % on a 10 s record)
    opt = minimize_scalar(cost, bounds=(a, b), method="bounded", options={"xatol": 1e-5})
    log_tau = float(opt.x) if opt.fun <= costs[i] else float(grid[i])
    tau = float(np.exp(log_tau))
    at_bound = log_tau - lo < 1e-3 or hi - log_tau < 1e-3
    return tau, "tau_at_bound" if at_bound else "optimal", n_eval


def _projected_rss(C: FloatArray, Y: FloatArray) -> float:
    """Residual sum of squares of ``Y`` after projecting out the few columns of ``C``.

    The cost of the ``tau`` search: a reduced QR of the equilibrated columns (no solve
    for the coefficients, which the cost does not need); a column that the earlier ones
    already span (``|r_jj|`` below 1e-13) is left out, as a rank-revealing solve would.
    Non-finite columns raise :class:`EstimationError`.
    """
    norms = np.sqrt(np.einsum("ij,ij->j", C, C))
    _check_columns(norms)
    keep = norms > 0
    q, r = np.linalg.qr(C[:, keep] / norms[keep])
    q = q[:, np.abs(np.diag(r)) > 1e-13]
    R = Y - q @ (q.T @ Y)
    return float(np.einsum("ij,ij->", R, R))


def _residual_sigma(Y: FloatArray, rss: FloatArray, n: int, p: int) -> FloatArray:
    """Residual std per output (``tau`` counted as a parameter), floored at round-off."""
    dof = max(n - p - 1, 1)
    # an exact fit (noise-free data) has sigma = 0: floor it at round-off so that the
    # weighted Jacobian stays finite (the covariance is then ~0, not NaN)
    y_scale = np.sqrt(np.mean(Y * Y, axis=0)) if Y.size else np.ones(Y.shape[1])
    return np.asarray(np.maximum(np.sqrt(rss / dof), 1e-13 * np.maximum(y_scale, 1e-300)))


def _lag_design_derivative(
    cache: _LagRegressors,
    A_all: FloatArray,
    n_poly: int,
    n_in: int,
    tau: float,
    initial_state: bool,
) -> FloatArray:
    """``d/dtau`` of the design matrix ``A_all`` (only the lag and state columns vary)."""
    dA = np.zeros_like(A_all)
    lag_d = cache.lag_derivative(tau)
    dA[:, n_poly : n_poly + n_in] = lag_d.T
    if initial_state:
        dA[:, -1] = cache.state_derivative(tau)
    return dA


def _joint_jacobian(
    A: FloatArray, dA: FloatArray, theta: FloatArray, sigma: FloatArray
) -> FloatArray:
    """Weighted Jacobian of every output's residuals over ``[theta_0, ..., tau]``."""
    n, p = A.shape
    n_out = theta.shape[1]
    jac = np.zeros((n_out * n, n_out * p + 1))
    for k in range(n_out):
        rows = slice(k * n, (k + 1) * n)
        jac[rows, k * p : (k + 1) * p] = A / sigma[k]
        jac[rows, -1] = (dA @ theta[:, k]) / sigma[k]
    return jac


def _check_finite_fit(jac: FloatArray, theta: FloatArray, tau: float) -> None:
    """Raise :class:`EstimationError` when the fit at ``tau`` is not finite."""
    if not (np.all(np.isfinite(jac)) and np.all(np.isfinite(theta))):
        raise EstimationError(
            f"the first-order fit produced non-finite values at tau = {tau:.4g} s (the "
            "readings or commands are degenerate: check that phi moves with u)",
            status="non_finite", solver="varpro",
        )


def _joint_covariance(
    jac: FloatArray, A: FloatArray, dA: FloatArray, theta: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Joint covariance over ``[theta, tau]`` and each output's influence matrix."""
    n, p = A.shape
    n_out = theta.shape[1]
    try:
        scale = np.sqrt(np.einsum("ij,ij->j", jac, jac))
        scale[scale == 0] = 1.0
        js = jac / scale
        cov = np.linalg.pinv(js.T @ js) / np.outer(scale, scale)
        # per-output sensitivity of theta to a perturbation of the loss frames (tau
        # included in the local model, then dropped): rows of J (J'J)^-1
        influence = np.zeros((n_out, n, p + 1))
        for k in range(n_out):
            jk = np.column_stack([A, dA @ theta[:, k]])
            sk = np.sqrt(np.einsum("ij,ij->j", jk, jk))
            sk[sk == 0] = 1.0
            hk = np.linalg.pinv((jk / sk).T @ (jk / sk)) / np.outer(sk, sk)
            influence[k] = jk @ hk
    except np.linalg.LinAlgError as exc:
        raise EstimationError(
            f"the covariance of the first-order fit could not be computed ({exc}): the "
            "regressors are degenerate", status="linalg", solver="varpro",
        ) from exc
    return cov, influence


# ------------------------------------------------------------------------------ basis


@dataclass(frozen=True)
class BasisSolution:
    """Raw basis fit."""

    theta: FloatArray  # (n_out, p)
    names: tuple[str, ...]
    design: FloatArray  # (N_all, p)
    fitted: FloatArray  # (n_out, N_all)
    cov: FloatArray  # (n_out, p, p)
    sigma: FloatArray
    influence: FloatArray  # (n_out, n_loss, p)
    solver: str
    status: str
    iterations: int
    cost: float
    hyper: dict[str, float]


def basis_design(
    t: FloatArray,
    t_u: FloatArray,
    u: FloatArray,
    basis: Any,
    *,
    t0: float,
    offset: bool,
    velocity: bool,
    gravity: bool,
    hold: str,
) -> tuple[FloatArray, tuple[str, ...], int]:
    """Design matrix ``[poly | ∬(f_k * u_j)]`` (N, p); names; number of poly columns.

    ``t0`` must be ``t[0]``. Exponential bases use the cached-integral identity of the
    module docstring (one O(M) filter per element; a finite horizon ``H`` through
    ``f_H * u = (f * u - e^{-H/tau} (f * u)(. - H)) / (1 - e^{-H/tau})``); the result
    equals :func:`~evrctl.identification.signals.basis_filtered_double_integral` with
    ``history=True``. FIR bases use that function directly.
    """
    if hasattr(basis, "taus"):
        taus = np.asarray(basis.taus, dtype=np.float64)
        reg = _LagRegressors(t_u, u, t, t0, hold).columns_many(taus)
        if basis.horizon is not None and np.isfinite(basis.horizon):
            hz = float(basis.horizon)
            shifted = _LagRegressors(t_u + hz, u, t, t0, hold).columns_many(taus)
            decay = np.exp(-hz / taus)[None, :, None]
            reg = (reg - decay * shifted) / (1.0 - decay)
    else:
        reg = basis_filtered_double_integral(
            t_u, u, basis, t, t0=t0, hold=hold, history=True  # type: ignore[arg-type]
        )
    n_in, nb, _ = reg.shape
    poly, pnames = _poly_columns(t - t0, offset, velocity, gravity)
    cols = poly + [reg[j, k] for j in range(n_in) for k in range(nb)]
    names = tuple(pnames + [f"c[{j},{k}]" for j in range(n_in) for k in range(nb)])
    return np.stack(cols, axis=1), names, len(poly)


def kernel_matrix(kind: str, n: int, alpha: float, rho: float = 0.9) -> FloatArray:
    """Stable-spline prior covariance of ``n`` ordered coefficients (unit scale).

    ``"tc"``: ``alpha^max(i,j)``; ``"dc"``: ``alpha^((i+j)/2) rho^|i-j|``.
    """
    i = np.arange(1, n + 1, dtype=np.float64)
    if kind == "tc":
        return np.asarray(alpha ** np.maximum.outer(i, i), dtype=np.float64)
    return np.asarray(
        alpha ** (np.add.outer(i, i) / 2) * rho ** np.abs(np.subtract.outer(i, i)),
        dtype=np.float64,
    )


def _marginal_likelihood_hyper(
    A: FloatArray, y: FloatArray, n_poly: int, n_in: int, nb: int, kind: str
) -> tuple[float, float, float, float]:
    """Hyperparameters ``(gamma, alpha, rho, sigma^2)`` maximising the restricted likelihood.

    Model: ``y = A_p theta_p + A_c c + e``, ``e ~ N(0, sigma^2 I)``, flat prior on the
    polynomial part (projected out), ``c ~ N(0, sigma^2 gamma K(alpha, rho))`` per input.
    ``sigma^2`` is concentrated out (closed form) and the likelihood is evaluated in the
    ``n_c``-dimensional Woodbury form (no N x N matrices); ``alpha`` (and ``rho`` for "dc")
    on a grid, ``log gamma`` by a bounded scalar search per grid point.
    """
    from scipy.optimize import minimize_scalar

    if n_poly:
        qp, _ = np.linalg.qr(A[:, :n_poly])
        Ac = A[:, n_poly:] - qp @ (qp.T @ A[:, n_poly:])
        yc = y - qp @ (qp.T @ y)
    else:
        Ac, yc = A[:, n_poly:], y
    n_eff = A.shape[0] - n_poly
    sc = np.sqrt(np.einsum("ij,ij->j", Ac, Ac))
    sc[sc == 0] = 1.0
    G = Ac.T @ Ac
    g = Ac.T @ yc
    yy = float(yc @ yc)
    log_g_scale = float(np.log(n_eff / float(np.mean(sc**2))))  # gamma ~ 1/mean Gram diag

    best = (np.inf, 1.0, 0.5, 0.9, yy / max(n_eff, 1))
    rhos = (0.9,) if kind == "tc" else (0.5, 0.9, 0.98)
    for rho in rhos:
        for alpha in (0.3, 0.5, 0.7, 0.8, 0.9, 0.95, 0.98, 0.995):
            K = np.kron(np.eye(n_in), kernel_matrix(kind, nb, alpha, rho))
            K = K + 1e-10 * float(np.trace(K)) / K.shape[0] * np.eye(K.shape[0])
            L = np.linalg.cholesky(K)
            LGL = L.T @ G @ L
            w = L.T @ g

            def nll(log_gamma: float, LGL: FloatArray = LGL, w: FloatArray = w) -> float:
                gam = float(np.exp(log_gamma))
                M = np.eye(LGL.shape[0]) + gam * LGL
                try:
                    c = np.linalg.cholesky(M)
                except np.linalg.LinAlgError:
                    return 1e300
                z = np.linalg.solve(c, w)
                Q = yy - gam * float(z @ z)
                if not Q > 0:
                    return 1e300
                return float(0.5 * (n_eff * np.log(Q / n_eff) + 2 * np.sum(np.log(np.diag(c)))))

            r = minimize_scalar(
                nll, bounds=(log_g_scale - 25, log_g_scale + 25), method="bounded",
                options={"xatol": 1e-3},
            )
            if r.fun < best[0]:
                gam = float(np.exp(r.x))
                M = np.eye(LGL.shape[0]) + gam * LGL
                z = np.linalg.solve(np.linalg.cholesky(M), w)
                best = (float(r.fun), gam, alpha, rho, (yy - gam * float(z @ z)) / n_eff)
    return best[1], best[2], best[3], best[4]


def solve_bounded_ls(
    A: FloatArray,
    y: FloatArray,
    lb: FloatArray,
    *,
    solver: str,
    reg: FloatArray | None = None,
) -> tuple[FloatArray, str, str, int]:
    """``min ||A x - y||^2 (+ x' reg x)`` s.t. ``x >= lb`` through ``qpsolvers``.

    Unbounded columns (``lb = -inf``, e.g. offset, velocity, gravity; ``reg`` must vanish
    on them) are eliminated exactly by a QR projection, the bounded ones are
    equilibrated, the reduced QP goes to ``solver`` and its solution is polished by an
    exact KKT solve on the detected free set. Returns ``(x, solver, status, iterations)``.
    """
    free_cols = ~np.isfinite(lb)
    bnd = ~free_cols
    if not bnd.any():
        sc = np.sqrt(np.einsum("ij,ij->j", A, A))
        sc[sc == 0] = 1.0
        Pf = (A / sc).T @ (A / sc)
        if reg is not None:
            Pf = Pf + reg / np.outer(sc, sc)
        x = np.linalg.lstsq(Pf, (A / sc).T @ y, rcond=None)[0] / sc
        return x, "lstsq", "optimal", 0
    import qpsolvers

    if solver not in qpsolvers.available_solvers:
        raise EstimationError(
            f"QP solver {solver!r} is not available; installed: "
            f"{', '.join(qpsolvers.available_solvers)} (hint: pass solver='proxqp' or install "
            "the solver's Python package)",
            status="unavailable",
            solver=solver,
        )
    Af, Ab = A[:, free_cols], A[:, bnd]
    if Af.shape[1]:
        qf, rf = np.linalg.qr(Af)
        Ab_p = Ab - qf @ (qf.T @ Ab)
        y_p = y - qf @ (qf.T @ y)
    else:
        Ab_p, y_p = Ab, y
    norms = np.sqrt(np.einsum("ij,ij->j", Ab_p, Ab_p))
    norms[norms == 0] = 1.0
    As = Ab_p / norms
    P = As.T @ As
    if reg is not None:
        P = P + reg[np.ix_(bnd, bnd)] / np.outer(norms, norms)
    P = (P + P.T) / 2
    q = -(As.T @ y_p)
    lbs = lb[bnd] * norms
    kwargs: dict[str, Any] = {}
    if solver == "proxqp":
        kwargs = {"eps_abs": 1e-9, "eps_rel": 0.0, "max_iter": 20000}
    elif solver == "cvxopt":
        kwargs = {"abstol": 1e-12, "reltol": 1e-12, "feastol": 1e-12}
    try:
        sol = qpsolvers.solve_problem(qpsolvers.Problem(P, q, lb=lbs), solver=solver, **kwargs)
    except Exception as exc:  # solver back-ends raise their own exception types
        raise EstimationError(
            f"QP solver {solver!r} failed: {exc} (hint: try another solver, e.g. "
            f"solver={'cvxopt' if solver != 'cvxopt' else 'proxqp'!r})",
            status="exception",
            solver=solver,
        ) from exc
    if sol.x is None or not np.all(np.isfinite(sol.x)):
        raise EstimationError(
            f"QP solver {solver!r} returned no solution (status found={sol.found}; hint: "
            "check the data for outliers or try another solver, e.g. solver='cvxopt')",
            status="not_found",
            solver=solver,
        )
    iters = 0
    info = sol.extras.get("info") if isinstance(sol.extras, dict) else None
    if info is not None and hasattr(info, "iter"):
        iters = int(info.iter)
    elif isinstance(sol.extras, dict) and "iterations" in sol.extras:
        iters = int(sol.extras["iterations"])
    reg_s = None if reg is None else reg[np.ix_(bnd, bnd)] / np.outer(norms, norms)
    xb, kkt = _polish(As, y_p, reg_s, np.asarray(sol.x, dtype=np.float64), lbs)
    if not kkt and not sol.found:
        raise EstimationError(
            f"QP solver {solver!r} stopped at a point that violates the optimality "
            f"conditions (found={sol.found}; hint: try another solver, e.g. "
            f"solver={'cvxopt' if solver != 'cvxopt' else 'proxqp'!r})",
            status="not_optimal",
            solver=solver,
        )
    status = "optimal" if sol.found else "polished"
    x = np.zeros(A.shape[1])
    x[bnd] = xb / norms
    if Af.shape[1]:
        x[free_cols] = np.linalg.solve(rf, qf.T @ (y - Ab @ x[bnd]))
    return x, solver, status, iters


def _polish(
    As: FloatArray,
    ys: FloatArray,
    Rc: FloatArray | None,
    x: FloatArray,
    lb: FloatArray,
) -> tuple[FloatArray, bool]:
    """Refine a QP point of ``min ||As x - ys||^2 + x'Rc x``, ``x >= lb``.

    One exact least-squares solve on the solver's free set (entries clearly above their
    bound), kept if feasible and not worse; then the KKT conditions are checked with a
    tolerance relative to the gradient scale. Returns the point and whether KKT holds.
    """
    if Rc is not None:
        w, V = np.linalg.eigh((Rc + Rc.T) / 2)
        Ls = (V * np.sqrt(np.clip(w, 0.0, None))).T
        As = np.vstack([As, Ls])
        ys = np.concatenate([ys, np.zeros(Ls.shape[0])])

    def cost(z: FloatArray) -> float:
        r = As @ z - ys
        return float(r @ r)

    x = np.maximum(x, lb)
    span = max(float(np.abs(x).max()), 1e-300)
    active = x <= lb + 1e-7 * span
    free = ~active
    if free.any():
        xn = np.where(active, lb, x)
        xn[free] = np.linalg.lstsq(
            As[:, free], ys - As[:, active] @ xn[active], rcond=None
        )[0]
        if np.all(xn >= lb) and cost(xn) <= cost(x):
            x = xn
    grad = As.T @ (As @ x - ys)
    g_scale = 1.0 + float(np.abs(As.T @ ys).max())
    on_bound = x <= lb + 1e-7 * span
    ok = bool(
        np.all(np.abs(grad[~on_bound]) <= 1e-5 * g_scale)
        and np.all(grad[on_bound] >= -1e-5 * g_scale)
    )
    return x, ok


def basis_fit(
    A_all: FloatArray,
    names: tuple[str, ...],
    n_poly: int,
    n_in: int,
    nb: int,
    phi: FloatArray,
    loss: NDArray[np.bool_],
    *,
    nonnegative: bool,
    regularization: str | float | None,
    solver: str,
) -> BasisSolution:
    """Fit every output of the basis model; see the module docstring."""
    A = A_all[loss]
    n, p = A.shape
    n_out = phi.shape[0]
    lb = np.full(p, -np.inf)
    if nonnegative:
        lb[n_poly:] = 0.0
    theta = np.zeros((n_out, p))
    cov = np.zeros((n_out, p, p))
    influence = np.zeros((n_out, n, p))
    sigma = np.zeros(n_out)
    hyper: dict[str, float] = {}
    used, status, iters = "lstsq", "optimal", 0
    cost = 0.0
    for k in range(n_out):
        y = phi[k, loss]
        reg = None
        if regularization is not None:
            if isinstance(regularization, str):
                if regularization not in ("tc", "dc"):
                    raise ArgumentError(
                        "regularization",
                        None,
                        f"regularization must be None, 'tc', 'dc' or a float, got "
                        f"{regularization!r}",
                    )
                gam, alpha, rho, s2 = _marginal_likelihood_hyper(
                    A, y, n_poly, n_in, nb, regularization
                )
                K = np.kron(np.eye(n_in), kernel_matrix(regularization, nb, alpha, rho))
                hyper = {"gamma": gam, "alpha": alpha, "rho": rho, "sigma2": s2}
                reg_c = np.linalg.pinv(gam * K, rcond=1e-12, hermitian=True)
            else:
                lam_r = float(regularization)
                if not np.isfinite(lam_r) or lam_r < 0:
                    raise ArgumentError(
                        "regularization", None, f"a ridge weight must be >= 0, got {lam_r!r}"
                    )
                # ridge relative to the mean diagonal of the coefficient Gram matrix
                gc = A[:, n_poly:]
                reg_c = lam_r * float(np.mean(np.einsum("ij,ij->j", gc, gc))) * np.eye(p - n_poly)
                hyper = {"ridge": lam_r}
            reg = np.zeros((p, p))
            reg[n_poly:, n_poly:] = reg_c
        x, used, status, iters = solve_bounded_ls(A, y, lb, solver=solver, reg=reg)
        theta[k] = x
        r = y - A @ x
        cost += float(r @ r) + (float(x @ reg @ x) if reg is not None else 0.0)
        # covariance over *all* parameters (bounds ignored): conservative, and it shows
        # the weak directions of an ill-conditioned basis instead of hiding them behind
        # the active set
        dof = max(n - p, 1)
        sigma[k] = np.sqrt(float(r @ r) / dof)
        H = A.T @ A
        if reg is not None:
            H = H + reg
        sc = np.sqrt(np.diag(H))
        sc[sc == 0] = 1.0
        w, V = np.linalg.eigh(H / np.outer(sc, sc))
        w = np.maximum(w, 1e-15 * float(w.max()))
        Hi = (V / w) @ V.T / np.outer(sc, sc)
        cov[k] = sigma[k] ** 2 * Hi
        influence[k] = A @ Hi
    fitted = (A_all @ theta.T).T
    return BasisSolution(
        theta=theta,
        names=names,
        design=A_all,
        fitted=fitted,
        cov=cov,
        sigma=sigma,
        influence=influence,
        solver=used,
        status=status,
        iterations=iters,
        cost=cost,
        hyper=hyper,
    )
