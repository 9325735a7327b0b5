"""Benchmark (not a test) of robustness sweeps (docs/sweeps.md): `tools/bench sweep`.

(1) Simulation speed per core of one sweep run: the real engine in-process
    (densort.Engine, virtual clock, supervisor) on the thesis sweep's moves, with
    the reference plant integrator (RK4, 2 sub-steps) and the sweep's
    (RK4 with the inertia frozen over the sub-step, 1 sub-step); simulated s per
    wall s, median of REPS runs, the ratio, and the largest change of a joint's
    peak error between the two.
(2) Ray's per-task overhead: N_EMPTY empty tasks on one CPU, wall time per task.
(3) Sweep throughput in runs per second per core: RUNS runs of the thesis spec
    in a plain loop in this process, then the same runs on Ray (in-process
    cluster of CPUS CPUs, the default batch), in the same benchmark run.
(4) Result size: bytes per row of the Parquet table.

Environment: DENSORT_BENCH_RUNS (default 120), DENSORT_BENCH_CPUS (default 2).
"""

from __future__ import annotations

import copy
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import densort
from densort.study import sweep as sw

RUNS = int(os.environ.get("DENSORT_BENCH_RUNS", "120"))
CPUS = int(os.environ.get("DENSORT_BENCH_CPUS", "2"))
REPS = 5
N_EMPTY = 400


def _empty():
    return None


def engine_speed(spec: sw.Spec, integrator: str, substeps: int):
    s = copy.deepcopy(spec)
    s.base["plant"]["integrator"] = integrator
    s.base["plant"]["substeps"] = substeps
    s.uncertainty = {}
    rates, row = [], None
    ctrl = next(c for c in s.controllers if c["name"] == "vs_certified")
    for _ in range(REPS):
        r = sw.run_one(s, 0, ctrl)
        rates.append(r["sim_s"] / r["wall_s"])
        row = r
    return statistics.median(rates), min(rates), max(rates), row


def main() -> int:
    spec = sw.load_spec(densort.data_path("sweeps/thesis.yaml"))
    print(f"### sweep benchmark ({time.strftime('%Y-%m-%d')}, {os.cpu_count()} cores, shared)")
    ref = engine_speed(spec, "rk4", 2)
    fast = engine_speed(spec, "rk4_frozen_rigid_body", 1)
    peaks_ref = np.array([ref[3][f"peak_deg_{j}"] for j in range(1, 7)])
    peaks_fast = np.array([fast[3][f"peak_deg_{j}"] for j in range(1, 7)])
    change = float(np.max(np.abs(peaks_fast - peaks_ref) / peaks_ref))
    print(
        f"(1) one run, the real engine in-process, certified VS, thesis moves ({ref[3]['sim_s']:.1f} s simulated), "
        f"median of {REPS}:"
    )
    print(f"    RK4, 2 sub-steps:                  {ref[0]:6.0f}x real time (min {ref[1]:.0f}, max {ref[2]:.0f})")
    print(
        f"    RK4 frozen rigid body, 1 sub-step: {fast[0]:6.0f}x real time (min {fast[1]:.0f}, max {fast[2]:.0f}); "
        f"{fast[0] / ref[0]:.2f}x; largest peak-error change {100 * change:.3f} % (target <= 1 %)"
    )
    import ray

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        f = ray.remote(num_cpus=1)(_empty)
        ray.get([f.remote() for _ in range(20)])  # warm the worker
        t0 = time.perf_counter()
        ray.get([f.remote() for _ in range(N_EMPTY)])
        per_task = (time.perf_counter() - t0) / N_EMPTY
    finally:
        ray.shutdown()
    run_s = fast[3]["wall_s"]
    print(
        f"(2) Ray per-task overhead (empty task, 1 CPU, {N_EMPTY} tasks): {1e3 * per_task:.2f} ms per task "
        f"= {100 * per_task / run_s:.2f} % of one run ({run_s:.3f} s)"
    )
    s = copy.deepcopy(spec)
    s.scenarios = max(1, RUNS // len(s.controllers))
    runs = sw.all_runs(s)
    t0, c0 = time.perf_counter(), time.process_time()
    rows = [sw.run_one(s, k, s.controllers[c]) for k, c in runs]
    loop_rate = len(rows) / (time.perf_counter() - t0)
    loop_cpu_rate = len(rows) / (time.process_time() - c0)
    ray.init(num_cpus=CPUS, include_dashboard=False, log_to_driver=False)
    try:
        with tempfile.TemporaryDirectory() as d:  # warm-up: Ray starts its workers
            warm = copy.deepcopy(s)
            warm.name = "warmup"
            sw.run_sweep(warm, d, runs=sw.all_runs(warm)[: 2 * CPUS], batch=1, progress=False)
        with tempfile.TemporaryDirectory() as d:
            res = sw.run_sweep(s, d, progress=False)
            size = (Path(d) / "results.parquet").stat().st_size
            t = sw.read_table(Path(d) / "results.parquet")
    finally:
        ray.shutdown()
    ray_rate = res["rows"] / res["wall_s"]
    ray_cpu_rate = t.num_rows / float(np.sum(t.column("cpu_s").to_numpy()))
    print(
        f"(3) {len(runs)} runs of the thesis spec: plain loop in one process {loop_rate:.2f} runs/s (1 core); "
        f"Ray {res['cpus']} CPUs, batch {res['batch']}: {ray_rate:.2f} runs/s = {ray_rate / res['cpus']:.2f} runs/s "
        f"per core ({ray_rate / res['cpus'] / loop_rate:.2f}x the loop per core; workers started before)"
    )
    print(
        f"    per CPU second actually spent (the machine is shared: a 'CPU' is less than a core): loop "
        f"{loop_cpu_rate:.2f} runs per CPU s, Ray workers {ray_cpu_rate:.2f} runs per CPU s "
        f"({ray_cpu_rate / loop_cpu_rate:.2f}x; the task's own work, without Ray's {1e3 * per_task:.2f} ms per task)"
    )
    print(
        f"(4) Parquet table: {size} bytes for {t.num_rows} rows x {t.num_columns} columns = "
        f"{size / t.num_rows:.0f} bytes per row"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
