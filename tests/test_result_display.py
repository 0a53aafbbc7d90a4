"""Every result object shows itself briefly: ``repr`` under 1,000 characters with array
shapes instead of values, ``str`` = ``summary()``, and an HTML form for notebooks.

Before the ``ResultDisplay`` mixin, ``repr()`` printed every array: a 500-sample
``SimulationResult`` was 41 k characters, ``SlidingFit`` 78 k, ``BodyHull`` 71 k,
``ImpulseEstimate`` 38 k, ``JumpPlan`` 20 k.

How a result class joins (e.g. the task results once the tasks are restructured):
inherit :class:`evrctl._results.ResultDisplay`, declare the dataclass with
``repr=False``, add a factory to ``FACTORIES`` below and remove its name from
``NOT_YET_ADOPTED``. ``test_every_result_class_is_covered`` finds result classes by
itself (public dataclasses with ``summary`` or ``to_dict``), so a new one cannot be
forgotten.
"""

from __future__ import annotations

import dataclasses
import functools
import html
import importlib
import inspect
import pkgutil
import re
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from evrctl._results import MAX_REPR, ResultDisplay

N = 500  # samples: the size at which the old reprs were tens of kilobytes

#: Result classes that do not use the mixin yet (none: every result class has adopted it;
#: a new one without it fails ``test_every_result_class_is_covered``).
NOT_YET_ADOPTED: set[str] = set()

PACKAGES = ("evrctl.models", "evrctl.identification", "evrctl.synthesis", "evrctl.tasks",
            "evrctl.hardware")


# ----------------------------------------------------------------------------- factories
def _simulation() -> Any:
    from evrctl.models import DoubleIntegrator

    t = np.linspace(0.0, 5.0, N)
    return DoubleIntegrator(2.0).simulate(t, np.sin(t))


def _mimo_simulation() -> Any:
    from evrctl.models import ConvolutionModel, ExponentialBasis

    model = ConvolutionModel(ExponentialBasis.logspaced(0.01, 0.5, 20), np.ones((2, 3, 20)) / 20)
    t = np.linspace(0.0, 2.0, N)
    return model.simulate(t, np.vstack([np.sin(t), np.cos(t), t]), outputs="all")


def _embodied() -> Any:
    from evrctl.identification import fit_unbiased
    from evrctl.identification.signals import double_integral

    t = np.linspace(0.0, 10.0, N)
    u = np.sin(3 * t)
    phi = 1.0 + 2.0 * double_integral(t, u, t, t0=0.0)[0]
    return fit_unbiased(t, phi + 1e-3 * np.random.default_rng(0).standard_normal(N), u)


def _two_axis_embodied() -> Any:
    from evrctl.identification import fit_unbiased
    from evrctl.identification.signals import double_integral

    t = np.linspace(0.0, 10.0, N)
    u = np.vstack([np.sin(3 * t), np.cos(2 * t)])
    phi = 1.0 + 2.0 * double_integral(t, u, t, t0=0.0)
    return fit_unbiased(t, phi, u)


def _velocity_loop() -> Any:
    from evrctl.identification.velocity_loop import fit_velocity_loop, velocity_loop_displacement

    t_u = np.arange(N) * 0.02
    u = np.cos(2 * np.pi * t_u / 3)
    x = velocity_loop_displacement(t_u, u, t_u, period=0.02, leak=0.1, lag=0.05)
    return fit_velocity_loop(t_u, 2.0 + 4.0 * x, u, t_u, period=0.02, lag=0.05)


def _sliding() -> Any:
    from evrctl.identification import sliding_fit
    from evrctl.identification.signals import double_integral

    t = np.arange(N) / 50.0
    u = np.cos(2 * np.pi * t / 3)
    return sliding_fit(t, 10.0 - 2.0 * double_integral(t, u, t, t0=0.0)[0], u, window=3.0)


def _impulse() -> Any:
    from evrctl.identification import fit_impulse_response
    from evrctl.models import LaggedActuator

    t_u = np.arange(0.0, 6.0, 1e-3)
    u = 5.0 + np.sin(2 * np.pi * t_u)
    x = LaggedActuator(0.5, 0.1, 2.5).simulate(t_u, u, [0, 0, 5.0]).outputs[0]
    return fit_impulse_response(t_u[::12], x[::12], u, t_u)


def _impulse_excitation() -> Any:
    from evrctl.identification import impulse_excitation

    t_u = np.arange(0.0, 6.0, 1e-3)
    return impulse_excitation(t_u[::12], 5.0 + np.sin(2 * np.pi * t_u), t_u, noise_std=1e-3)


def _plan() -> Any:
    from evrctl.synthesis import plan_jump

    return plan_jump(lambda t: np.exp(-t / 0.1) / 0.1, v_launch=20.0, stroke=0.6)


def _structure() -> Any:
    from evrctl.identification.actuator_structure import fit_actuator_structure
    from evrctl.identification.velocity_loop import velocity_loop_displacement

    dt = 0.02
    t_u = np.arange(0.0, 12.0, dt)
    u = -1.1 * np.cos(2 * np.pi * t_u / 3) - 0.04 * np.cos(2 * np.pi * t_u / 10)
    tf = np.arange(0.0, 12.0, 1 / 30)
    x = velocity_loop_displacement(t_u, u, tf - 0.03, period=dt, leak=0.1, lag=0.08)
    phi = (1.5 - x) / 0.15 + 1e-4 * np.random.default_rng(0).standard_normal(tf.size)
    slow = -0.04 * np.cos(2 * np.pi * t_u / 10)
    return fit_actuator_structure(tf, phi, u, t_u, period=dt, leak=0.1,
                                  bands={"0.1 Hz": slow, "1/3 Hz": u - slow})


def _hull() -> Any:
    from evrctl.synthesis import BodyHull

    angle = np.linspace(0.0, 2 * np.pi, N, endpoint=False)
    return BodyHull.from_touches(angle, 1.0 + 0.1 * np.cos(3 * angle))


def _pid_state() -> Any:
    from evrctl.synthesis import EmbodiedPID

    pid = EmbodiedPID(1.0, 0.5)
    pid.update(np.ones(N), np.zeros(N), dt=0.1)  # one loop per element
    return pid.state


def _launch() -> Any:
    from evrctl.synthesis import launch_velocity

    return launch_velocity(3.0, 9.81, 45.0, degrees=True)


def _clearance() -> Any:
    from evrctl.synthesis import fits_through

    return fits_through(_hull(), 2.5)


def _touch() -> Any:
    from evrctl.hardware.rover import Rover
    from evrctl.tasks import touch

    return touch(Rover(b=2.0, distance=1.0, seed=0), seed=0)


def _clear() -> Any:
    from evrctl.hardware.rover import Rover
    from evrctl.tasks import clear

    rover = Rover(target="opening", opening_width=0.3, pan_radius=0.0, seed=0)
    return clear(rover, body_width=0.254, seed=0)


@functools.cache
def _jump() -> Any:
    """One evaluated jump on the default jumper (projected camera), computed once."""
    from evrctl.hardware.mujoco_jumper import MujocoJumper
    from evrctl.tasks.jump import evaluate_jump, jump

    with MujocoJumper(render="projected", seed=0) as plant:
        return evaluate_jump(jump(plant, seed=0))


def _bump() -> Any:
    from evrctl.tasks.jump_phases.tilt import ExtensionBump

    off = np.linspace(0.0, 2.0, N)
    return ExtensionBump(tuple((1.0, 10) for _ in range(N)), off, 0.05 * np.sin(off), 0.05,
                         0.01)


def _flight() -> Any:
    from evrctl.hardware.mujoco_jumper import Flight

    return Flight(0.0, (0.0, 0.0, 4.1), (1.0, 0.0, 3.0), "start platform", 0.7,
                  (3.03, 0.0, 4.1), "landing platform", 3.0, 3.0)


def _link_status() -> Any:
    from evrctl.hardware._fake_ep import FakeEP
    from evrctl.hardware.robomaster import RoboMasterEP

    with FakeEP() as fake, RoboMasterEP("127.0.0.1", fake.port, pace=False,
                                        connect_timeout=0.5) as ep:
        ep.reset(seed=0)
        ep.step([0.5, 0.0])
        return ep.status


def _measurement() -> Any:
    from evrctl.hardware.camera import PinholeCamera, Rectangle
    from evrctl.hardware.vision import measure_width

    cam = PinholeCamera(640, 360, fov=90.0, seed=0)
    img = cam.render([Rectangle(0.0, 0.0, 1.0, 0.2, 0.2, (40, 40, 200))])
    return measure_width(img, hsv_low=(170, 120, 70), hsv_high=(10, 255, 255),
                         fx=cam.fx, cx=cam.cx)


def _log_fit() -> Any:
    from evrctl.identification.logs import example_log, identify, load_log

    return identify(load_log(example_log("rover_touch.csv"),
                             controls=example_log("rover_touch_controls.csv")))


#: One factory per result class (several for classes whose size depends on the input).
FACTORIES: dict[str, list[Callable[[], Any]]] = {
    "evrctl.models._simulate.SimulationResult": [_simulation, _mimo_simulation],
    "evrctl.models.impulse_response.ImpulseResponse": [lambda: _impulse().impulse_response],
    "evrctl.identification.embodied.EmbodiedEstimate": [_embodied, _two_axis_embodied],
    "evrctl.identification.embodied.EstimateStd": [lambda: _embodied().std],
    "evrctl.identification.embodied.SlidingFit": [_sliding],
    "evrctl.identification.excitation.ExcitationReport": [lambda: _embodied().excitation],
    "evrctl.identification.velocity_loop.VelocityLoopEstimate": [_velocity_loop],
    "evrctl.identification.impulse.ImpulseEstimate": [_impulse],
    "evrctl.identification.impulse.ImpulseStd": [lambda: _impulse().std],
    "evrctl.identification.impulse.ImpulseValidation": [lambda: _impulse().validation],
    "evrctl.identification._impulse_excitation.ImpulseExcitationReport": [_impulse_excitation],
    "evrctl.identification.actuator_structure.StructureEstimate": [_structure],
    "evrctl.identification.actuator_structure.StructureCandidate": [
        lambda: _structure().candidates[0]],
    "evrctl.identification.actuator_structure.StructureValidation": [
        lambda: _structure().validation],
    "evrctl.identification.actuator_structure.BandEstimate": [lambda: _structure().bands[0]],
    "evrctl.synthesis.jump.JumpPlan": [_plan],
    "evrctl.synthesis.jump.LaunchVelocity": [_launch],
    "evrctl.synthesis.contact.BodyHull": [_hull],
    "evrctl.synthesis.contact.ClearanceDecision": [_clearance],
    "evrctl.synthesis.pid.PIDState": [_pid_state],
    "evrctl.identification.logs.RecordedLog": [lambda: _log_fit().log],
    "evrctl.identification.logs.LogFit": [_log_fit],
    "evrctl.identification.logs.CandidateFit": [lambda: _log_fit().candidates[-1]],
    "evrctl.tasks.touch.TouchResult": [_touch],
    "evrctl.tasks.touch.Timeline": [lambda: _touch().timeline],
    "evrctl.tasks.clear.ClearResult": [_clear],
    "evrctl.tasks.jump.JumpResult": [_jump],
    "evrctl.tasks.jump.JumpOutcome": [lambda: _jump().outcome],
    "evrctl.tasks.jump_phases.calibrate.HopMeasurement": [lambda: _jump().hops[0]],
    "evrctl.tasks.jump_phases.tilt.TiltMeasurement": [lambda: _jump().tilt],
    "evrctl.tasks.jump_phases.identify.AdaptiveRound": [lambda: _jump().rounds[0]],
    "evrctl.tasks.jump_phases.tilt.ExtensionBump": [_bump],
    "evrctl.hardware.mujoco_jumper.Flight": [_flight],
    "evrctl.hardware.robomaster.LinkStatus": [_link_status],
    "evrctl.hardware.vision.Measurement": [_measurement],
}


def _qualname(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def _result_classes() -> dict[str, type]:
    """Public dataclasses with ``summary`` or ``to_dict`` in the packages' modules."""
    found: dict[str, type] = {}
    for pkg in PACKAGES:
        package = importlib.import_module(pkg)
        modules = [package] + [
            importlib.import_module(info.name)
            for info in pkgutil.iter_modules(package.__path__, pkg + ".")
        ]
        for mod in modules:
            for name in getattr(mod, "__all__", []):
                obj = getattr(mod, name)
                if (inspect.isclass(obj) and dataclasses.is_dataclass(obj)
                        and (hasattr(obj, "summary") or hasattr(obj, "to_dict"))):
                    found[_qualname(obj)] = obj
    return found


def test_every_result_class_is_covered() -> None:
    classes = _result_classes()
    missing = [n for n, c in classes.items() if n not in NOT_YET_ADOPTED
               and not (issubclass(c, ResultDisplay) and n in FACTORIES)]
    assert not missing, f"result classes without the ResultDisplay mixin or a factory: {missing}"
    assert set(FACTORIES) <= set(classes)


def test_not_yet_adopted_list_is_current() -> None:
    classes = _result_classes()
    stale = [n for n in NOT_YET_ADOPTED
             if n not in classes or issubclass(classes[n], ResultDisplay)]
    assert not stale, f"adopted or gone, remove from NOT_YET_ADOPTED (and add a factory): {stale}"


CASES = [(name, k, f) for name, fs in FACTORIES.items() for k, f in enumerate(fs)]


@pytest.mark.parametrize(("name", "k", "factory"), CASES,
                         ids=[f"{n.rsplit('.', 1)[-1]}-{k}" for n, k, _ in CASES])
def test_short_repr_str_and_html(name: str, k: int, factory: Callable[[], Any]) -> None:
    obj = factory()
    assert _qualname(type(obj)) == name
    text = repr(obj)
    assert len(text) < MAX_REPR, f"{len(text)} characters: {text[:200]}..."
    assert text.startswith(type(obj).__name__ + "(") and text.endswith(")")
    assert "array([" not in text and "\n" not in text  # shapes, not values
    arrays = [f.name for f in dataclasses.fields(obj) if f.repr and not f.name.startswith("_")
              and isinstance(getattr(obj, f.name), np.ndarray) and getattr(obj, f.name).size > 50]
    shapes = re.findall(r"<array \(([0-9, ]*)\)", text)
    assert not arrays or shapes  # the big arrays are shown by their shapes
    assert str(obj) == obj.summary() and len(str(obj)) > 0
    page = obj._repr_html_()
    assert page.startswith("<pre") and html.escape(obj.summary()) in page


def test_repr_names_key_scalars() -> None:
    est = _embodied()
    text = repr(est)
    assert f"d_over_b={est.d_over_b:.6g}" in text and "excitation=ExcitationReport(ok=True" in text
    sim = _simulation()
    assert "outputs=<array (1, 500)>" in repr(sim) and "model='DoubleIntegrator" in repr(sim)
    assert "g_over_b=" in repr(_impulse())


def test_repr_is_capped_whatever_the_fields() -> None:
    @dataclasses.dataclass(frozen=True, repr=False)
    class Wide(ResultDisplay):
        a: float
        names: tuple[str, ...]

    wide = Wide(1.0, tuple(f"signal_{i}" for i in range(5000)))
    assert len(repr(wide)) < MAX_REPR and "<tuple of 5000>" in repr(wide)
    many = dataclasses.make_dataclass(
        "Many", [(f"field_{i}", float) for i in range(200)], bases=(ResultDisplay,),
        frozen=True, repr=False,
    )(*range(200))
    text = repr(many)
    assert len(text) <= MAX_REPR and text.endswith("...)")
