"""The README's example runs and prints the right answer."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_has_the_two_setup_commands() -> None:
    text = README.read_text()
    bash = re.findall(r"```bash\n(.*?)```", text, flags=re.S)
    assert any("evrctl jump" in b and "pip install" in b for b in bash)
    assert any("pytest" in b and "pip install" in b for b in bash)


def test_readme_example_recovers_the_width(capsys: pytest.CaptureFixture[str]) -> None:
    blocks = _python_blocks()
    assert blocks, "README has no python example"
    assert len(blocks[0].strip().splitlines()) <= 12
    namespace: dict[str, object] = {}
    exec(compile(blocks[0], str(README), "exec"), namespace)
    est = namespace["est"]
    assert abs(est.d_over_b - 0.15 / 2.0) < 1e-9  # type: ignore[attr-defined]
    assert "width = 0.0750 embodied units (true 0.0750)" in capsys.readouterr().out
