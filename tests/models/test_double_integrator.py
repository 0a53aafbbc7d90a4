"""DoubleIntegrator: closed forms, python-control agreement, bad input."""

from __future__ import annotations

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evrctl.exceptions import (
    ArgumentError,
    ArgumentTypeError,
    NonFiniteError,
    NonIncreasingTimeError,
    ShapeError,
)
from evrctl.models import DoubleIntegrator


def relerr(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


def zoh_sine_closed_form(
    b: float, omega: float, h: float, k: np.ndarray, p0: float, v0: float
) -> tuple[np.ndarray, np.ndarray]:
    """Exact response of x'' = b u to u(t) = sin(omega t_i) held on [t_i, t_i + h).

    Per step: v_{i+1} = v_i + b h u_i and x_{i+1} = x_i + h v_i + b h^2 u_i / 2, so
        v_k = v0 + b h S0_k,   x_k = p0 + v0 t_k + b h^2 ((k - 1/2) S0_k - S1_k)
    with S0_k = sum_{i<k} sin(i theta), S1_k = sum_{i<k} i sin(i theta), theta = omega h,
    the imaginary parts of the geometric sums
        sum_{i<k} z^i   = (z^k - 1) / (z - 1)
        sum_{i<k} i z^i = z (1 - k z^(k-1) + (k-1) z^k) / (1 - z)^2,   z = exp(i theta).
    """
    z = np.exp(1j * omega * h)
    s0 = ((z**k - 1.0) / (z - 1.0)).imag
    s1 = (z * (1.0 - k * z ** (k - 1) + (k - 1) * z**k) / (1.0 - z) ** 2).imag
    t = k * h
    v = v0 + b * h * s0
    x = p0 + v0 * t + b * h * h * ((k - 0.5) * s0 - s1)
    return x, v


class TestClosedForm:
    def test_constant_input_exact(self) -> None:
        b, u0, p0, v0 = -1.7, 0.8, 0.3, -2.0
        rng = np.random.default_rng(1)
        t = np.cumsum(rng.uniform(0.001, 0.05, 60))  # irregular grid
        for hold in ("zoh", "linear"):
            res = DoubleIntegrator(b).simulate(t, np.full(t.size, u0), [p0, v0], hold=hold)
            tau = t - t[0]
            assert relerr(res.outputs[0], p0 + v0 * tau + 0.5 * b * u0 * tau**2) < 1e-12
            assert relerr(res.state("v[0]"), v0 + b * u0 * tau) < 1e-12

    def test_zoh_sinusoid_exact(self) -> None:
        b, omega, h, p0, v0 = 0.7, 2 * np.pi / 3, 0.01, 0.2, -0.1
        k = np.arange(2001)
        t = k * h
        res = DoubleIntegrator(b).simulate(t, np.sin(omega * t), [p0, v0], hold="zoh")
        x, v = zoh_sine_closed_form(b, omega, h, k, p0, v0)
        assert relerr(res.outputs[0], x) < 1e-10
        assert relerr(res.states[1], v) < 1e-10

    def test_linear_hold_converges_to_continuous_sinusoid(self) -> None:
        # continuous closed form of x'' = b sin(w t): x = p0 + v0 t + b (t/w - sin(w t)/w^2)
        b, omega, p0, v0, T = 1.3, 2 * np.pi, 0.5, 0.25, 3.0
        errs = []
        for n in (301, 601):
            t = np.linspace(0.0, T, n)
            res = DoubleIntegrator(b).simulate(t, np.sin(omega * t), [p0, v0], hold="linear")
            exact = p0 + v0 * t + b * (t / omega - np.sin(omega * t) / omega**2)
            errs.append(relerr(res.outputs[0], exact))
        assert errs[0] < 3e-4  # ~ (omega h)^2 / 12 interpolation error of the hold
        assert 3.5 < errs[0] / errs[1] < 4.5  # second-order convergence of linear hold

    def test_multi_axis_is_independent_axes(self) -> None:
        t = np.linspace(0.0, 2.0, 101)
        u = np.vstack([np.ones_like(t), -2 * np.ones_like(t), np.cos(t)])
        res3 = DoubleIntegrator(0.5, axes=3).simulate(t, u, np.arange(6.0))
        for i in range(3):
            res1 = DoubleIntegrator(0.5).simulate(t, u[i], [2.0 * i, 2.0 * i + 1])
            np.testing.assert_allclose(res3.outputs[i], res1.outputs[0], rtol=1e-13, atol=1e-13)
        assert res3.state_labels == ("x[0]", "v[0]", "x[1]", "v[1]", "x[2]", "v[2]")


@settings(max_examples=20, deadline=None)
@given(
    b=st.floats(0.05, 20.0) | st.floats(-20.0, -0.05),
    seed=st.integers(0, 2**31 - 1),
    hold=st.sampled_from(["zoh", "linear"]),
)
def test_embodied_invariance(b: float, seed: int, hold: str) -> None:
    """x'' = b u driven by u / b is the unit-gain double integrator (b cancels)."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.01, 0.1, 20))
    u = rng.normal(size=t.size)
    x0 = rng.normal(size=2)
    r_b = DoubleIntegrator(b).simulate(t, u / b, x0, hold=hold)  # type: ignore[arg-type]
    r_1 = DoubleIntegrator(1.0).simulate(t, u, x0, hold=hold)  # type: ignore[arg-type]
    np.testing.assert_allclose(r_b.states, r_1.states, rtol=1e-10, atol=1e-12)


class TestPythonControl:
    @pytest.fixture
    def setup(self) -> tuple[DoubleIntegrator, np.ndarray, np.ndarray, np.ndarray]:
        t = np.linspace(0.0, 5.0, 501)
        u = np.vstack([np.sin(3 * t) + 0.2, np.cos(1.1 * t) - t / 5])
        return DoubleIntegrator(2.5, axes=2), t, u, np.array([0.1, -0.2, 0.3, 0.4])

    def test_linear_hold_matches_forced_response(self, setup: tuple) -> None:
        # control.forced_response interpolates u linearly between samples
        model, t, u, x0 = setup
        fr = control.forced_response(model.to_ss(), t, u, X0=x0)
        res = model.simulate(t, u, x0, hold="linear")
        assert relerr(res.states, fr.states) < 1e-9
        assert relerr(res.outputs, fr.outputs) < 1e-9

    def test_zoh_matches_c2d_forced_response(self, setup: tuple) -> None:
        model, t, u, x0 = setup
        sysd = control.c2d(model.to_ss(), t[1] - t[0], "zoh")
        fr = control.forced_response(sysd, t, u, X0=x0)
        res = model.simulate(t, u, x0)
        assert relerr(res.states, fr.states) < 1e-9

    def test_to_ss_names_and_matrices(self) -> None:
        sys = DoubleIntegrator(3.0, axes=2).to_ss()
        assert sys.state_labels == ["x[0]", "v[0]", "x[1]", "v[1]"]
        assert sys.input_labels == ["u[0]", "u[1]"]
        assert sys.output_labels == ["x[0]", "x[1]"]
        np.testing.assert_array_equal(sys.B, [[0, 0], [3, 0], [0, 0], [0, 3]])
        assert sys.isctime()


class TestObject:
    def test_repr_eq_hash_with_gain(self) -> None:
        m = DoubleIntegrator(2.0, axes=2)
        assert repr(m) == "DoubleIntegrator(b=2.0, axes=2)"
        assert m == DoubleIntegrator(2, axes=2)
        assert m != DoubleIntegrator(2.0)
        assert hash(m) == hash(DoubleIntegrator(2.0, axes=2))
        assert m.with_gain(0.5) == DoubleIntegrator(0.5, axes=2)
        assert m.dc_gain() == 2.0

    def test_result_summary_dict_plot(self) -> None:
        import json

        import matplotlib

        matplotlib.use("Agg")
        res = DoubleIntegrator().simulate(np.linspace(0, 1, 11), np.ones(11))
        assert "x[0]" in res.summary()
        d = res.to_dict()
        json.dumps(d)
        assert d["outputs"][0][-1] == pytest.approx(0.5)
        fig = res.plot(states=True)
        assert len(fig.axes[0].lines) == 2


class TestBadInput:
    def test_b_zero(self) -> None:
        with pytest.raises(ArgumentError) as e:
            DoubleIntegrator(0.0)
        assert e.value.argument == "b"

    def test_b_nan(self) -> None:
        with pytest.raises(NonFiniteError) as e:
            DoubleIntegrator(float("nan"))
        assert e.value.argument == "b"

    def test_b_not_a_number(self) -> None:
        with pytest.raises(ArgumentTypeError):
            DoubleIntegrator("1.0")  # type: ignore[arg-type]

    def test_axes_zero(self) -> None:
        with pytest.raises(ArgumentError) as e:
            DoubleIntegrator(axes=0)
        assert e.value.argument == "axes"

    def test_nan_in_time(self) -> None:
        with pytest.raises(NonFiniteError) as e:
            DoubleIntegrator().simulate([0.0, np.nan, 2.0], [1.0, 1.0, 1.0])
        assert (e.value.argument, e.value.index) == ("t", 1)

    def test_nan_in_input(self) -> None:
        with pytest.raises(NonFiniteError) as e:
            DoubleIntegrator().simulate([0.0, 1.0, 2.0], [1.0, 1.0, np.inf])
        assert (e.value.argument, e.value.index) == ("u", 2)  # index into u as given

    def test_non_increasing_time(self) -> None:
        with pytest.raises(NonIncreasingTimeError) as e:
            DoubleIntegrator().simulate([0.0, 1.0, 1.0, 2.0], np.ones(4))
        assert (e.value.argument, e.value.index) == ("t", 2)

    def test_decreasing_time(self) -> None:
        with pytest.raises(NonIncreasingTimeError) as e:
            DoubleIntegrator().simulate([0.0, 1.0, 0.5], np.ones(3))
        assert e.value.index == 2

    def test_time_2d(self) -> None:
        with pytest.raises(ShapeError) as e:
            DoubleIntegrator().simulate(np.zeros((2, 2)), np.ones(4))
        assert e.value.argument == "t"

    def test_input_length_mismatch(self) -> None:
        with pytest.raises(ShapeError) as e:
            DoubleIntegrator().simulate([0.0, 1.0, 2.0], [1.0, 1.0])
        assert e.value.argument == "u"

    def test_input_wrong_axes(self) -> None:
        with pytest.raises(ShapeError) as e:
            DoubleIntegrator(axes=2).simulate([0.0, 1.0], [1.0, 1.0])
        assert e.value.argument == "u"

    def test_x0_wrong_size(self) -> None:
        with pytest.raises(ShapeError) as e:
            DoubleIntegrator().simulate([0.0, 1.0], [1.0, 1.0], x0=[1.0, 2.0, 3.0])
        assert e.value.argument == "x0"

    def test_bad_hold(self) -> None:
        with pytest.raises(ArgumentError) as e:
            DoubleIntegrator().simulate([0.0, 1.0], [1.0, 1.0], hold="cubic")  # type: ignore[arg-type]
        assert e.value.argument == "hold"

    def test_value_error_compatible(self) -> None:
        with pytest.raises(ValueError):
            DoubleIntegrator().simulate([1.0, 0.0], [1.0, 1.0])
