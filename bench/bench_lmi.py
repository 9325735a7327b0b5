"""Benchmark (not a test): LMI design time (cvxpy + Clarabel), thesis PID gains.
Six per-joint problems, and the coupled 18-state problem; median of 7 after one
warm-up (which compiles the parametrised problem once). Run: tools/bench lmi"""

import time

import numpy as np

from densort.design import lmi


def median_time(f, reps=7):
    f()  # warm-up / compile
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


if __name__ == "__main__":
    kp, kv, ki = [80] * 6, [80] * 6, [4] * 6
    t6 = median_time(lambda: lmi.design_arm(kp, kv, ki, per_joint=True))
    t18 = median_time(lambda: lmi.design_arm(kp, kv, ki, per_joint=False))
    c = lmi.design_arm(kp, kv, ki, per_joint=True)
    tv = median_time(lambda: lmi.verify(c.P, c.F, c.alpha, c.A, c.B, c.decay_rate))
    print(f"six per-joint designs: {t6 * 1e3:.1f} ms (target <= 1 s: {'met' if t6 <= 1 else 'NOT met'})")
    print(f"18-state design:       {t18 * 1e3:.1f} ms (target <= 1 s: {'met' if t18 <= 1 else 'NOT met'})")
    print(f"verify (18 states, 2001 frequencies): {tv * 1e3:.1f} ms")
