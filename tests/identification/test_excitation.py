"""Tests of the excitation figure and the excitation signals."""

from __future__ import annotations

import json

import numpy as np
import pytest

from evrctl.exceptions import ArgumentError, ExcitationError
from evrctl.identification.excitation import (
    DEFAULT_THRESHOLD,
    excitation,
    excitation_signal,
)
from evrctl.identification.signals import double_integral
from evrctl.models import DoubleIntegrator


def test_gram_matrix_by_hand() -> None:
    t = np.linspace(0.0, 3.0, 91)
    u = np.cos(2 * np.pi * t / 3)
    rep = excitation(t, u)
    t0 = t[45]
    J = double_integral(t, u, t, t0=t0)[0]
    A = np.column_stack([np.ones_like(t), t - t0, J])
    A = A / np.linalg.norm(A, axis=0)
    G = A.T @ A
    np.testing.assert_allclose(rep.gram, G, atol=1e-14)
    eig = np.linalg.eigvalsh(G)
    assert rep.min_eigenvalue == pytest.approx(eig[0], rel=1e-12)
    assert rep.condition_number == pytest.approx(eig[-1] / eig[0], rel=1e-10)
    assert rep.t0 == t0 and rep.ok and rep.threshold == DEFAULT_THRESHOLD
    assert rep.figure == rep.min_eigenvalue
    json.dumps(rep.to_dict())
    assert "min eigenvalue" in rep.summary()


def test_figure_is_invariant_to_units_of_u_and_time() -> None:
    t = np.linspace(0.0, 3.0, 91)
    u = np.cos(2 * np.pi * t / 3) + 0.2 * np.sin(5 * t)
    a = excitation(t, u).min_eigenvalue
    assert excitation(t, 1e-6 * u).min_eigenvalue == pytest.approx(a, rel=1e-9)
    assert excitation(10 * t + 7.0, u).min_eigenvalue == pytest.approx(a, rel=1e-7)


def test_not_exciting_cases() -> None:
    t = np.linspace(0.0, 3.0, 91)
    zero = excitation(t, np.zeros_like(t))
    assert not zero.ok and zero.min_eigenvalue == 0.0 and np.isinf(zero.condition_number)
    assert "zero" in zero.reason
    with pytest.raises(ExcitationError) as info:
        zero.raise_if_not_ok()
    assert info.value.figure == 0.0 and info.value.threshold == DEFAULT_THRESHOLD
    assert "threshold" in str(info.value)
    # a push before the window, coasting inside it (constant velocity)
    t_u = np.linspace(-1.0, 3.0, 401)
    u = np.where(t_u < -0.5, 2.0, 0.0)
    assert not excitation(t, u, t_u).ok
    # too short
    short = excitation(t[:3], np.cos(t[:3]))
    assert not short.ok and short.min_samples == 4
    with pytest.raises(ExcitationError, match="frames"):
        short.raise_if_not_ok()
    # a constant non-zero command is a parabola: exciting
    assert excitation(t, np.ones_like(t)).ok
    # a very high threshold rejects a weak window
    assert not excitation(t, np.cos(2 * np.pi * t / 3), threshold=0.9).ok
    with pytest.raises(ArgumentError):
        excitation(t, np.ones_like(t), threshold=2.0)


def test_multiaxis_gram() -> None:
    t = np.linspace(0.0, 2.0, 61)
    u = np.vstack([np.cos(3 * t), np.sin(2 * t)])
    rep = excitation(t, u)
    assert rep.gram.shape == (5, 5) and rep.ok


def test_sine_matches_the_paper_and_its_position_amplitude() -> None:
    t = np.arange(0.0, 9.0, 0.001)
    u = excitation_signal("sine", t, position_amplitude=0.25, frequency=1 / 3)
    assert u[0] == pytest.approx(0.25 * (2 * np.pi / 3) ** 2, rel=1e-12)
    assert u[0] == pytest.approx(1.0966, abs=1e-4)
    # from rest, x = X (1 - cos): peak-to-peak 2 X in embodied units (b = 1), 2 X b in metres
    for b in (1.0, 2.0):
        x = DoubleIntegrator(b=b).simulate(t, u, hold="linear").outputs[0]
        assert np.ptp(x) == pytest.approx(2 * 0.25 * b, rel=1e-4)
    a = excitation_signal("sine", t, amplitude=2.0, frequency=0.5, phase=np.pi / 2)
    np.testing.assert_allclose(a, 2.0 * np.cos(np.pi * t + np.pi / 2))


def test_multisine_design() -> None:
    t = np.arange(0.0, 20.0, 0.01)
    fr = [0.1, 0.2, 0.3, 0.5, 0.8, 1.3]
    u = excitation_signal("multisine", t, amplitude=1.5, frequencies=fr)
    assert np.abs(u).max() == pytest.approx(1.5, rel=1e-12)
    flat = excitation_signal("multisine", t, amplitude=1.5, frequencies=fr, phases="zero")
    crest = lambda v: np.abs(v).max() / np.sqrt(np.mean(v**2))  # noqa: E731
    assert crest(u) < crest(flat)  # Schroeder phases lower the crest factor
    spec = np.abs(np.fft.rfft(u))
    f = np.fft.rfftfreq(t.size, 0.01)
    for fk in fr:
        k = int(np.argmin(np.abs(f - fk)))
        assert spec[k] > 0.1 * spec.max()
    # band, a 0 Hz line, random phases reproducible by seed
    b1 = excitation_signal("multisine", t, amplitude=1.0, band=(0.0, 2.0), n_frequencies=5)
    assert np.abs(b1).max() == pytest.approx(1.0)
    r1 = excitation_signal("multisine", t, amplitude=1.0, band=(0.1, 2.0), phases="random", seed=4)
    r2 = excitation_signal("multisine", t, amplitude=1.0, band=(0.1, 2.0), phases="random", seed=4)
    np.testing.assert_array_equal(r1, r2)
    # position-amplitude normalisation: peak of the steady oscillation
    p = excitation_signal("multisine", t, position_amplitude=0.2, frequencies=[0.25, 0.5])
    w = 2 * np.pi * np.array([0.25, 0.5])
    ph = -np.pi * np.arange(1, 3) * np.arange(0, 2) / 2
    basis = np.cos(np.outer(t, w) + ph).sum(axis=1)
    scale = float(p @ basis / (basis @ basis))
    x = -(np.cos(np.outer(t, w) + ph) @ (scale / w**2))
    assert np.abs(x).max() == pytest.approx(0.2, rel=1e-9)
    with pytest.raises(ArgumentError):
        excitation_signal("multisine", t, amplitude=1.0)
    with pytest.raises(ArgumentError):
        excitation_signal("multisine", t, position_amplitude=1.0, frequencies=[0.0, 1.0])


def test_chirp_and_prbs() -> None:
    t = np.arange(0.0, 10.0, 0.001)
    c = excitation_signal("chirp", t, amplitude=1.0, frequency=0.2, f_end=2.0)
    assert np.abs(c).max() == pytest.approx(1.0, abs=1e-6)
    zc = np.flatnonzero(np.diff(np.sign(c)) != 0)
    assert np.diff(zc[:3]).mean() > np.diff(zc[-3:]).mean()  # frequency rises
    cp = excitation_signal("chirp", t, position_amplitude=0.1, frequency=0.2, f_end=2.0)
    assert np.abs(cp[-10:]).max() > np.abs(cp[:10]).max()  # envelope grows with f^2
    p1 = excitation_signal("prbs", t, amplitude=0.5, frequency=0.5, seed=3)
    p2 = excitation_signal("prbs", t, amplitude=0.5, frequency=0.5, seed=3)
    p3 = excitation_signal("prbs", t, amplitude=0.5, frequency=0.5, seed=9)
    np.testing.assert_array_equal(p1, p2)
    assert not np.array_equal(p1, p3)
    assert set(np.unique(p1)) == {-0.5, 0.5}
    bits = np.flatnonzero(np.diff(p1) != 0)
    assert np.all(np.diff(bits) % 500 == 0)  # bit period 1 / (4 f) = 0.5 s
    assert excitation(t[::10], p1[::10]).ok


def test_amplitude_limits_and_errors() -> None:
    t = np.arange(0.0, 3.0, 0.01)
    with pytest.raises(ArgumentError, match="u_max"):
        excitation_signal("sine", t, amplitude=2.0, u_max=1.0)
    c = excitation_signal("sine", t, amplitude=2.0, u_max=1.0, limit="clip")
    assert np.abs(c).max() == 1.0
    s = excitation_signal("sine", t, amplitude=2.0, u_max=1.0, limit="scale")
    np.testing.assert_allclose(s, 0.5 * excitation_signal("sine", t, amplitude=2.0))
    with pytest.raises(ArgumentError):
        excitation_signal("sine", t)
    with pytest.raises(ArgumentError):
        excitation_signal("sine", t, amplitude=1.0, position_amplitude=1.0)
    with pytest.raises(ArgumentError):
        excitation_signal("sine", t, amplitude=-1.0)
    with pytest.raises(ArgumentError):
        excitation_signal("square", t, amplitude=1.0)  # type: ignore[arg-type]
    with pytest.raises(ArgumentError):
        excitation_signal("sine", t, amplitude=1.0, u_max=1.0, limit="wrap")  # type: ignore[arg-type]
