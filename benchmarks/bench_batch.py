"""Throughput of ``plan_batch`` on the example parts: parts per minute with 1 and 2 Dask workers,
and the overhead of Dask over the plain in-process loop for one worker.

Each configuration plans every part of examples/parts into a fresh folder (nothing skipped), a
few times; the table shows the median wall time. Clusters are started (and their workers warmed
by importing hertzfix) before timing; the start-up time is reported on its own. Note that the
in-process loop lets numpy/BLAS use several threads, while Dask workers run with one
(OMP/MKL/OPENBLAS_NUM_THREADS=1, set by the nanny).

    python benchmarks/bench_batch.py [--quick] [--runs N] [--json]
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

PARTS = Path(__file__).resolve().parents[1] / "examples" / "parts"


def _settings(quick: bool):
    from hertzfix.app.cli import build_parser, plan_settings

    opts = (["--candidates", "250", "--restarts", "1", "--time-limit", "3"] if quick else
            ["--candidates", "600", "--restarts", "2", "--time-limit", "10"])
    return plan_settings(build_parser().parse_args(["plan", "x", "--out", "y", *opts])), opts


def _warm():
    import hertzfix.app.library  # noqa: F401  (imports cvxpy, trimesh, matplotlib, ...)
    return os.getpid()


def _time_batch(parts, settings, runs, **kw):
    from hertzfix.app.library import plan_batch

    walls, counts = [], None
    for _ in range(runs):
        with tempfile.TemporaryDirectory() as out:
            t = time.perf_counter()
            recs = plan_batch(parts, settings, out, **kw)
            walls.append(time.perf_counter() - t)
        counts = {s: sum(r.status == s for r in recs) for s in ("ok", "failed", "skipped")}
    return statistics.median(walls), walls, counts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small plans, one run each")
    ap.add_argument("--runs", type=int, default=None, help="runs per configuration (default 3)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = ap.parse_args(argv)
    runs = args.runs or (1 if args.quick else 3)
    warnings.simplefilter("ignore")
    import distributed

    settings, opts = _settings(args.quick)
    parts = sorted(PARTS.glob("*.stl"))
    _warm()
    rows = []
    med, walls, counts = _time_batch(parts, settings, runs, workers=1)
    rows.append({"executor": "in-process loop", "workers": 1, "startup_s": 0.0,
                 "median_s": med, "runs_s": walls, "counts": counts})
    for n in (1, 2):
        t = time.perf_counter()
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                           dashboard_address=None, silence_logs=logging.ERROR)
        client = distributed.Client(cluster)
        client.run(_warm)
        startup = time.perf_counter() - t
        try:
            med, walls, counts = _time_batch(parts, settings, runs, client=client)
        finally:
            client.close()
            cluster.close()
        rows.append({"executor": "dask LocalCluster", "workers": n, "startup_s": startup,
                     "median_s": med, "runs_s": walls, "counts": counts})
    for r in rows:
        r["parts_per_minute"] = 60 * len(parts) / r["median_s"]
    loop, dask1 = rows[0]["median_s"], rows[1]["median_s"]
    result = {"benchmark": "plan_batch", "parts": [p.name for p in parts], "plan_options": opts,
              "runs": runs, "cpus": os.cpu_count(), "load_average": os.getloadavg(),
              "rows": rows, "dask_overhead_1_worker": {"seconds": dask1 - loop,
                                                       "relative": dask1 / loop - 1},
              "speedup_2_over_1_dask_workers": rows[1]["median_s"] / rows[2]["median_s"]}
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"plan_batch on {len(parts)} example parts ({' '.join(opts)}), median of {runs} "
          f"run(s); {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    print(f"{'executor':<20} {'workers':>7} {'start s':>8} {'median s':>9} {'parts/min':>10}  "
          "ok/failed")
    for r in rows:
        c = r["counts"]
        print(f"{r['executor']:<20} {r['workers']:>7} {r['startup_s']:8.2f} {r['median_s']:9.2f} "
              f"{r['parts_per_minute']:10.2f}  {c['ok']}/{c['failed']}")
    o = result["dask_overhead_1_worker"]
    print(f"Dask overhead, 1 worker vs the loop: {o['seconds']:+.2f} s ({o['relative']:+.1%}); "
          f"2 workers vs 1: {result['speedup_2_over_1_dask_workers']:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
