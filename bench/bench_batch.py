"""The batch forms of densort.Dynamics against a Python loop of the per-state
calls: median of 5 runs over N random states, Release build.
    .venv/bin/python bench/bench_batch.py"""

import time

import numpy as np

import densort

d = densort.Dynamics(densort.vp6242())
rng = np.random.default_rng(0)
N = 10000
Q, QD, QDD = (rng.uniform(-1, 1, (N, 6)) for _ in range(3))


def median_s(f, k=5):
    ts = []
    for _ in range(k):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return sorted(ts)[k // 2]


for name, batch, loop in (
    (
        "inverse dynamics",
        lambda: d.inverse_dynamics_batch(Q, QD, QDD),
        lambda: [d.inverse_dynamics(*x) for x in zip(Q, QD, QDD)],
    ),
    ("mass matrix", lambda: d.mass_matrix_batch(Q), lambda: [d.mass_matrix(q) for q in Q]),
    ("gravity", lambda: d.gravity_batch(Q), lambda: [d.gravity(q) for q in Q]),
):
    b, l = median_s(batch), median_s(loop)
    print(
        f"{name:17s} N={N}: batch {b * 1e6 / N:5.2f} us/state, Python loop {l * 1e6 / N:5.2f} us/state, "
        f"loop / batch {l / b:4.1f}"
    )
