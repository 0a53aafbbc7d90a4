"""ImpulseResponse: interpolation, DC gain, normalisation, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from evrctl.exceptions import ArgumentError, NonFiniteError, NonIncreasingTimeError, ShapeError
from evrctl.models import ConvolutionModel, ExponentialBasis, ImpulseResponse, LaggedActuator


def test_from_lagged_actuator_dc_gain() -> None:
    t = np.linspace(0.0, 3.0, 30001)
    g = ImpulseResponse.from_model(LaggedActuator(0.2, 0.1), t)
    # trapezoid rule on (b/tau) e^{-t/tau} with step h overestimates by b (h/tau)^2 / 12
    h = t[1]
    assert g.dc_gain() == pytest.approx(0.2 * (1 + (h / 0.1) ** 2 / 12), rel=1e-9)
    assert g.normalized().dc_gain() == pytest.approx(1.0, rel=1e-14)
    assert g.is_siso and g.duration == 3.0


def test_from_mimo_model() -> None:
    coeffs = np.array([[[1.0, 0.5]], [[0.0, 2.0]]])
    model = ConvolutionModel(ExponentialBasis([0.05, 0.2]), coeffs)
    t = np.linspace(0.0, 4.0, 40001)
    g = ImpulseResponse.from_model(model, t)
    assert g.values.shape == (2, 1, t.size)
    np.testing.assert_allclose(g.dc_gain(), model.dc_gain(), rtol=1e-6)
    np.testing.assert_allclose(g.normalized().dc_gain(), np.ones((2, 1)), rtol=1e-14)
    np.testing.assert_allclose(g(np.array([0.0, 0.1])), model.impulse_response([0.0, 0.1]),
                               rtol=1e-6)
    assert g(0.5).shape == (2, 1)


def test_interpolation_is_linear_and_zero_outside() -> None:
    g = ImpulseResponse(np.array([0.0, 1.0, 3.0]), np.array([2.0, 4.0, 0.0]))
    np.testing.assert_allclose(g([-0.5, 0.0, 0.5, 2.0, 3.0, 3.5]), [0.0, 2.0, 3.0, 2.0, 0.0, 0.0])
    assert g.dc_gain() == pytest.approx(3.0 + 4.0)


def test_to_dict_summary_plot() -> None:
    import matplotlib

    matplotlib.use("Agg")
    g = ImpulseResponse(np.array([0.0, 1.0]), np.array([1.0, 1.0]))
    d = g.to_dict()
    assert json.loads(json.dumps(d))["dc_gain"] == 1.0
    assert "SISO" in g.summary()
    assert len(g.plot().axes) == 1


def test_frozen() -> None:
    g = ImpulseResponse(np.array([0.0, 1.0]), np.array([1.0, 1.0]))
    with pytest.raises(AttributeError):
        g.time = np.array([0.0, 2.0])  # type: ignore[misc]
    with pytest.raises(ValueError):
        g.values[0] = 3.0


def test_time_must_start_at_zero() -> None:
    with pytest.raises(ArgumentError) as e:
        ImpulseResponse(np.array([0.1, 1.0]), np.array([1.0, 1.0]))
    assert (e.value.argument, e.value.index) == ("time", 0)


def test_time_non_increasing() -> None:
    with pytest.raises(NonIncreasingTimeError) as e:
        ImpulseResponse(np.array([0.0, 1.0, 1.0]), np.ones(3))
    assert (e.value.argument, e.value.index) == ("time", 2)


def test_values_nan() -> None:
    with pytest.raises(NonFiniteError) as e:
        ImpulseResponse(np.array([0.0, 1.0]), np.array([1.0, np.nan]))
    assert (e.value.argument, e.value.index) == ("values", 1)


def test_values_wrong_length() -> None:
    with pytest.raises(ShapeError) as e:
        ImpulseResponse(np.array([0.0, 1.0]), np.ones(3))
    assert e.value.argument == "values"


def test_values_2d_rejected() -> None:
    with pytest.raises(ShapeError):
        ImpulseResponse(np.array([0.0, 1.0]), np.ones((1, 2)))


def test_zero_gain_cannot_be_normalised() -> None:
    with pytest.raises(ArgumentError):
        ImpulseResponse(np.array([0.0, 1.0, 2.0]), np.array([1.0, 0.0, -1.0])).normalized()
