"""Refresh the results page's data (``docs/results/``) from sweep output directories.

Run the sweeps of ``docs/results.rst`` (``out/...``), then ``python docs/make_results.py``.
Copies the CSVs and figures and writes the ``.inc`` tables the page includes.
"""

from __future__ import annotations

import csv
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from evrctl._sweep_figures import PAPER_TABLES, error_table  # noqa: E402

OUT = ROOT / "out"
RESULTS = ROOT / "docs" / "results"


def _rows(d: Path) -> list[dict[str, object]]:
    rows: list[dict[str, object]] = []
    for r in csv.DictReader((d / "results.csv").open()):
        rows.append({k: (float(v) if v.replace(".", "", 1).replace("-", "", 1).replace(
            "e", "", 1).isdigit() else v) for k, v in r.items()})
    return rows


def _table(rows: list[dict[str, object]], column: str, metric: str, caption: str) -> str:
    table = error_table(rows, column, metric)
    paper = PAPER_TABLES.get(column, {}).get(metric, {})
    cols = sorted({c for r in table.values() for c in r})
    unit = "cm"
    lines = [f".. list-table:: {caption}", "   :header-rows: 1", "",
             f"   * - {metric.replace('_error_pct', '').replace('_', ' ')} error (%)"]
    lines += [f"     - {column.replace('_', ' ')} {100 * c:g} {unit}" for c in cols]
    for b, vals in table.items():
        lines.append(f"   * - b = {b:g}")
        for c in cols:
            v = vals.get(c, float("nan"))
            p = paper.get(b, {}).get(c)
            lines.append(f"     - {v:.2f}" + (f" (paper {p:.2f})" if p is not None else ""))
    return "\n".join(lines) + "\n"


def main() -> int:
    RESULTS.mkdir(exist_ok=True)
    parts = []
    specs = [
        ("touch_table1", "distance", ["target_width_error_pct", "body_width_error_pct"],
         "Table 1 layout: initial distance x b"),
        ("touch_table2", "target_width", ["target_width_error_pct", "body_width_error_pct"],
         "Table 2 layout: target width x b (1.5 m)"),
        ("clear_table2", "opening_width", ["opening_width_error_pct"],
         "Table 2 layout: opening width x b (1.5 m)"),
    ]
    for render in ("image", "projected"):
        for name, column, metrics, caption in specs:
            d = OUT / f"{name}_{render}"
            if not (d / "results.csv").exists():
                continue
            rows = _rows(d)
            shutil.copy(d / "results.csv", RESULTS / f"{name}_{render}.csv")
            ok = sum(1 for r in rows if r.get("status") == "ok")
            parts.append(f"**{caption}, {render} camera** ({len(rows)} cells, status ok in "
                         f"{ok}; mean absolute error over the trials, the paper's value in "
                         "parentheses):\n")
            for metric in metrics:
                parts.append(_table(rows, column, metric, f"{caption} ({render})"))
            fig = d / f"{name.split('_')[0]}_widths.png"
            if fig.exists():
                target = RESULTS / f"{name}_{render}_widths.png"
                shutil.copy(fig, target)
                parts.append(f".. image:: /results/{target.name}\n   :width: 80%\n")
    if parts:
        (RESULTS / "touch_tables.inc").write_text("\n".join(parts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
