"""Sweep throughput: 8 jump cells on one worker vs two (process pool and Dask LocalCluster).

Prints the wall time of each backend and the speed-up over one worker, measured in the
same run, and checks that every backend wrote the same ``results.csv``. The Dask cluster
(2 worker processes on 127.0.0.1) is started and warmed up (evrctl imported on each
worker) before the timed sweep, as a long-lived cluster would be; the process pool is
timed cold (its start-up is part of the figure).

Run: ``python benchmarks/bench_sweep.py`` (``--cells 4`` for a quicker look).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from evrctl.sweep import sweep

GRID_8 = {"distance": [1.0, 2.5, 3.0, 4.0], "tau": [0.1, 0.15]}


def _timed(label: str, **kw: object) -> tuple[float, str]:
    out = Path(tempfile.mkdtemp(prefix=f"bench_sweep_{label}_"))
    t0 = time.perf_counter()
    res = sweep("jump", kw.pop("grid"), base={"render": "projected"}, out=out,  # type: ignore[arg-type]
                progress=False, figures=False, **kw)  # type: ignore[arg-type]
    wall = time.perf_counter() - t0
    statuses = sorted({r["status"] for r in res.rows})
    print(f"{label:<26} {wall:7.2f} s  ({len(res.rows)} cells on {res.backend}; "
          f"status {', '.join(statuses)})")
    return wall, (out / "results.csv").read_text()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=8, choices=(2, 4, 8))
    args = ap.parse_args()
    grid = dict(GRID_8)
    if args.cells <= 4:
        grid["tau"] = [0.1]
    if args.cells == 2:
        grid["distance"] = [1.0, 3.0]

    one, csv_one = _timed("1 worker (in process)", grid=grid, workers=1)
    pool, csv_pool = _timed("2 workers (process pool)", grid=grid, workers=2)
    ratios = {"process pool": one / pool}
    csvs = {"process pool": csv_pool}
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        print("dask.distributed not installed: skipping the LocalCluster measurement")
    else:
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          host="127.0.0.1", dashboard_address=None) as cluster:
            with Client(cluster) as client:
                client.run(lambda: __import__("evrctl.sweep") and None)
                client.run(lambda: __import__("evrctl.tasks.jump") and None)
            dask, csv_dask = _timed("2 workers (Dask cluster)", grid=grid,
                                    scheduler=cluster.scheduler_address)
        ratios["Dask LocalCluster"] = one / dask
        csvs["Dask LocalCluster"] = csv_dask
    for name, r in ratios.items():
        same = "same CSV" if csvs[name] == csv_one else "CSV DIFFERS"
        print(f"speed-up, 2 workers ({name}) / 1 worker: {r:.2f}x  ({same} as 1 worker; "
              f"target >= 1.6x)")


if __name__ == "__main__":
    main()
