"""Sweep throughput: 8 jump cells on one worker vs two.

Backends, all measured in this run on the same 8 cells (``render="projected"``):

* in process (1 worker) -- the baseline;
* a Dask ``LocalCluster`` with 1 and with 2 worker processes on 127.0.0.1, each started
  and warmed up (one jump cell run on every worker, so MuJoCo, CasADi and the imports are
  loaded) before the timed sweep, as a long-lived cluster would be;
* the local process pool with 2 workers, timed cold (its start-up is part of the figure).

Prints wall times, the speed-ups and whether every backend wrote the same
``results.csv``. Target: 2 workers >= 1.6x faster than 1. On a machine whose cores are
busy with other work the ratio is capped by what the scheduler gives; the load average is
printed alongside.

Run: ``python benchmarks/bench_sweep.py``.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

from evrctl.sweep import Cell, run_cell, sweep

GRID = {"distance": [1.0, 2.5, 3.0, 4.0], "tau": [0.1, 0.15]}
BASE: dict[str, Any] = {"render": "projected"}


def _timed(label: str, **kw: Any) -> tuple[float, str]:
    out = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    t0 = time.perf_counter()
    res = sweep("jump", GRID, base=BASE, out=out, progress=False, figures=False, **kw)
    wall = time.perf_counter() - t0
    statuses = ", ".join(sorted({str(r["status"]) for r in res.rows}))
    print(f"{label:<34} {wall:7.2f} s  ({len(res.rows)} cells; status {statuses})")
    return wall, (out / "results.csv").read_text()


def _warm_cluster(n_workers: int) -> Any:
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address=None)
    with Client(cluster) as client:
        warm = Cell("jump", {**BASE, "distance": 2.0}, 0, 99)
        client.run(run_cell, warm)  # on every worker
    return cluster


def main() -> None:
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    one, csv_one = _timed("1 worker, in process", workers=1)
    results = {}
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        print("dask.distributed not installed: skipping the LocalCluster measurements")
    else:
        for n in (1, 2):
            cluster = _warm_cluster(n)
            try:
                results[f"Dask LocalCluster, {n} worker{'s' if n > 1 else ''}"] = _timed(
                    f"Dask LocalCluster, {n} worker(s), warm", scheduler=cluster.scheduler_address)
            finally:
                cluster.close()
    results["process pool, 2 workers"] = _timed("process pool, 2 workers, cold", workers=2)
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    for name, (wall, csv) in results.items():
        same = "same CSV" if csv == csv_one else "CSV DIFFERS"
        print(f"speed-up of {name} over 1 worker in process: {one / wall:.2f}x ({same})")
    if "Dask LocalCluster, 1 worker" in results and "Dask LocalCluster, 2 workers" in results:
        r = results["Dask LocalCluster, 1 worker"][0] / results["Dask LocalCluster, 2 workers"][0]
        print(f"speed-up of the 2-worker over the 1-worker LocalCluster: {r:.2f}x "
              "(target >= 1.6x)")


if __name__ == "__main__":
    main()
