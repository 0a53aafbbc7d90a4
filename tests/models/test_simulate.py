"""The shared exact simulator: discretisation, step grouping, recursion paths."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from evrctl.exceptions import ShapeError
from evrctl.models import DoubleIntegrator, SimulationResult
from evrctl.models._simulate import (
    _group_steps,
    _recurse,
    discretize,
    simulate_discrete,
    simulate_lti,
)


def test_discretize_zoh_double_integrator() -> None:
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [2.0]])
    Phi, G0, G1 = discretize(A, B, 0.3, "zoh")
    np.testing.assert_allclose(Phi, [[1.0, 0.3], [0.0, 1.0]], rtol=1e-15)
    np.testing.assert_allclose(G0.ravel(), [2.0 * 0.3**2 / 2, 2.0 * 0.3], rtol=1e-14)
    assert not G1.any()


def test_discretize_linear_hold_first_order() -> None:
    # x' = -x/tau + u/tau with u ramping from u0 to u1 over h: closed form by hand
    tau, h = 0.2, 0.05
    Phi, G0, G1 = discretize(np.array([[-1 / tau]]), np.array([[1 / tau]]), h, "linear")
    e = np.exp(-h / tau)
    # response to u = u0 + (u1 - u0) s / h from x = 0:
    #   u0 (1 - e) + (u1 - u0) (1 - tau (1 - e) / h)
    np.testing.assert_allclose(Phi[0, 0], e, rtol=1e-15)
    np.testing.assert_allclose(G0[0, 0] + G1[0, 0], 1 - e, rtol=1e-14)
    np.testing.assert_allclose(G1[0, 0], 1 - tau * (1 - e) / h, rtol=1e-13)


def test_group_steps_uniform_linspace_is_one_group() -> None:
    labels, reps = _group_steps(np.linspace(0.0, 10.0, 10001))
    assert len(reps) == 1 and reps[0] == pytest.approx(1e-3, rel=1e-12)
    assert labels.max() == 0


def test_group_steps_irregular() -> None:
    t = np.array([0.0, 0.1, 0.2, 0.5, 0.6, 1.0])
    labels, reps = _group_steps(t)
    np.testing.assert_allclose(reps, [0.1, 0.3, 0.4], rtol=1e-12)
    np.testing.assert_array_equal(labels, [0, 0, 1, 0, 2])


@pytest.mark.parametrize("n", [2, 6, 20])  # scan (small), scan, loop (large)
def test_recursion_paths_agree_with_plain_loop(n: int) -> None:
    rng = np.random.default_rng(n)
    Phi = expm(0.05 * rng.normal(size=(n, n)))
    F = rng.normal(size=(n, 257))
    expected = F.copy()
    for k in range(1, F.shape[1]):
        expected[:, k] = Phi @ expected[:, k - 1] + F[:, k]
    got = _recurse([Phi], np.zeros(F.shape[1] - 1, dtype=np.intp), F.copy())
    np.testing.assert_allclose(got, expected, rtol=1e-11, atol=1e-11)


def test_recursion_with_decoupled_filters() -> None:
    rng = np.random.default_rng(0)
    Phi = np.zeros((5, 5))
    Phi[:2, :] = rng.normal(size=(2, 5)) * 0.3
    Phi[2:, 2:] = np.diag([0.9, 0.5, 0.99])
    F = rng.normal(size=(5, 100))
    expected = F.copy()
    for k in range(1, 100):
        expected[:, k] = Phi @ expected[:, k - 1] + F[:, k]
    got = _recurse([Phi], np.zeros(99, dtype=np.intp), F.copy())
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_simulate_discrete() -> None:
    X = simulate_discrete(np.array([[0.5]]), np.array([[1.0]]), np.ones((1, 4)), np.array([8.0]))
    np.testing.assert_allclose(X, [[8.0, 5.0, 3.5, 2.75]])


def test_single_sample() -> None:
    X = simulate_lti(np.zeros((1, 1)), np.ones((1, 1)), np.array([0.0]), np.ones((1, 1)),
                     np.array([3.0]))
    assert X.tolist() == [[3.0]]
    res = DoubleIntegrator().simulate([1.0], [1.0], [2.0, 0.0])
    assert res.outputs.tolist() == [[2.0]]


def test_time_offset_does_not_matter() -> None:
    t = np.linspace(0.0, 1.0, 51)
    u = np.sin(7 * t)
    r0 = DoubleIntegrator(0.3).simulate(t, u)
    r1 = DoubleIntegrator(0.3).simulate(t + 1000.0, u)
    np.testing.assert_allclose(r1.outputs, r0.outputs, rtol=1e-9, atol=1e-13)


def test_result_validates_shapes() -> None:
    with pytest.raises(ShapeError):
        SimulationResult(
            time=np.zeros(3),
            states=np.zeros((2, 3)),
            outputs=np.zeros((1, 2)),
            inputs=np.zeros((1, 3)),
            state_labels=("x", "v"),
            output_labels=("x",),
            input_labels=("u",),
        )


def test_result_state_lookup_error() -> None:
    res = DoubleIntegrator().simulate([0.0, 1.0], [1.0, 1.0])
    with pytest.raises(ValueError):
        res.state("q")
