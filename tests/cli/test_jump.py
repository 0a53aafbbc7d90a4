"""``evrctl jump``: the README's main job as it is written, the JSON report (percent,
``g_over_b``, inputs next to the truth they are compared with), a user-supplied plant."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from evrctl.cli import main


def test_readme_main_job(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                         monkeypatch: pytest.MonkeyPatch) -> None:
    # exactly `evrctl jump --plot jump.png` (README): rendered images, lands on the line
    from matplotlib.image import imread

    monkeypatch.chdir(tmp_path)
    code = main(["jump", "--plot", "jump.png"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "SUCCESS" in out and "(image render)" in out and "model mismatch: no" in out
    assert "+- 0.0000" not in out  # no estimate printed without its figures
    assert "predicted landing: on the line +- " in out and "(1-sigma)" in out
    img = imread(tmp_path / "jump.png")
    assert img.shape[1] >= 1100  # 7.5 in at 150 dpi


def test_json_report(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["jump", "--render", "projected", "--json", "--excitation-time", "6"])
    out = json.loads(capsys.readouterr().out)
    assert code == (0 if out["success"] else 1)
    assert out["schema"] == "evrctl.jump/2" and out["command"] == "jump"
    assert out["inputs"]["distance"] == 3.0 and out["inputs"]["excitation_time"] == 6.0
    # the unknown gain: inputs.b is the truth.b it is compared with (was gain 1 / b 0.2)
    assert out["inputs"]["b"] == pytest.approx(out["truth"]["b"]) == pytest.approx(0.2)
    assert set(out["outcome"]["landing"]) >= {"position", "aim_error_percent"}
    assert "aim_error" not in out["outcome"]["landing"] and "errors" not in out["outcome"]
    assert abs(out["outcome"]["landing"]["aim_error_percent"]) < 3.0
    assert set(out["errors_percent"]) == {"distance", "g_over_b", "tau"}
    assert abs(out["errors_percent"]["distance"]) < 3.0
    assert "g_over_b" in out["estimates"] and "gravity" not in out["estimates"]
    assert all("relative_std_percent" in r for r in out["rounds"])
    assert isinstance(out["model_mismatch"], bool) and isinstance(out["findings"], list)
    assert out["units"]["aim_error_percent"].startswith("percent")
    # the predicted landing's 1-sigma (fraction of d) and the tolerance it is held to
    assert 0.0 < out["plan"]["aim_std"] < 0.03 and out["inputs"]["aim_tolerance_percent"] == 3.0
    assert out["inputs"]["max_aim_std_percent"] == 50.0
    assert {k for k in out["plan"] if k.startswith("aim_std_")} >= {
        "aim_std_tilt", "aim_std_hop", "aim_std_direction", "aim_std_push"}
    assert main(["jump", "--distance", "-1"]) == 2
    assert main(["jump", "--render", "projected", "--aim-tolerance", "0"]) == 2


def test_old_spellings_warn_and_convert(capsys: pytest.CaptureFixture[str]) -> None:
    from evrctl.cli import build_parser

    parser = build_parser(commands=("jump",))
    args = parser.parse_args(["jump", "--gain", "1.5", "--oscillation-period", "8"])
    err = capsys.readouterr().err
    assert args.b == pytest.approx(0.3) and args.excitation_time == 8.0
    assert "--gain is deprecated, use --b (b = 2 gain / 10 kg)" in err
    assert "--oscillation-period is deprecated, use --excitation-time" in err
    assert "--gain" not in parser.format_help()  # hidden
    assert main(["jump", "--resolution", "200", "100"]) == 2
    assert "camera is square" in capsys.readouterr().err


def test_cli_runs_a_user_supplied_plant(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    # evrctl jump --plant MODULE:FACTORY: the factory gets the options it accepts; a
    # plant without ground truth is reported as such (not a silent None)
    (tmp_path / "my_jumper.py").write_text(
        "from dataclasses import replace\n"
        "from evrctl.hardware.mujoco_jumper import MujocoJumper\n"
        "class NoTruth(MujocoJumper):\n"
        "    def _observe(self, u, t):\n"
        "        return replace(super()._observe(u, t), truth={})\n"
        "def make(distance, b, seed=None):\n"
        "    return NoTruth(distance=distance, gain=b * 5.0, seed=seed, render='projected')\n"
        "def broken(**kw):\n"
        "    raise RuntimeError('no such robot')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    code = main(["jump", "--plant", "my_jumper:make", "--distance", "2.5", "--json",
                 "--excitation-time", "6"])
    out: dict[str, Any] = json.loads(capsys.readouterr().out)
    assert out["inputs"]["plant"] == "my_jumper:make"
    assert out["status"] == "jumped" and out["outcome"] is None and code == 0
    assert out["evaluation"].startswith("no ground truth") and out["truth"] == {}
    assert main(["jump", "--plant", "my_jumper:broken"]) == 2
    assert "no such robot" in capsys.readouterr().err
    assert main(["jump", "--plant", "nonexistent_module_xyz:make"]) == 2
    assert main(["jump", "--plant", "my_jumper"]) == 2
