"""Benchmark (not a test): closed-loop simulation speed through the Python
batch call (densort._core.Simulation.run, GIL released), thesis scenario,
CT + PID + VS at 1 kHz. If roboticstoolbox-python is importable, the same
closed loop (its rne for the controller, its fdyn-free RK4 via accel) is timed
in the same run for a ratio. Run: tools/bench sim"""

import time

import numpy as np

import densort
from densort import _core


def densort_rate(reps=7):
    sc = _core.load_scenario(str(densort.data_path("scenarios/thesis.yaml")))
    pid, vs, _ = _core.load_gains(str(densort.data_path("gains/thesis.yaml")))
    q0 = np.radians([0, 0, 90, 0, 0, 0])
    q1 = q0 + np.radians(45)
    rates = []
    for _ in range(reps):
        sim = _core.Simulation(sc, _core.ControllerKind.CTPID_VS, pid, vs)
        sim.reset(q0, q0)
        t0 = time.perf_counter()
        sim.run([(4.0, q1, 2.0), (14.0, q0, 2.0)], 25.0)
        rates.append(25.0 / (time.perf_counter() - t0))
    return float(np.median(rates)), sc.substeps


def rtb_rate(seconds=0.2, sub=2):
    """The same loop in roboticstoolbox-python: controller rne + plant RK4 on accel()."""
    import roboticstoolbox as rtb  # noqa: F401
    from roboticstoolbox import ERobot

    robot = ERobot.URDF(  # deprecated alias, kept for older rtb versions
        str(densort.data_path("vp6242.urdf"))
    )
    n = 6
    q = np.radians([0, 0, 90, 0, 0, 0])
    qd = np.zeros(n)
    dt = 1e-3
    steps = int(seconds / dt)
    t0 = time.perf_counter()
    for _k in range(steps):
        u = -80 * qd - 80 * (q - np.radians([0, 0, 90, 0, 0, 0]))
        tau = robot.rne(q, qd, u)
        h = dt / sub
        for _ in range(sub):

            def f(x, v, tau=tau):
                return v, robot.accel(x, v, tau)

            k1q, k1v = f(q, qd)
            k2q, k2v = f(q + h / 2 * k1q, qd + h / 2 * k1v)
            k3q, k3v = f(q + h / 2 * k2q, qd + h / 2 * k2v)
            k4q, k4v = f(q + h * k3q, qd + h * k3v)
            q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
            qd = qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return seconds / (time.perf_counter() - t0)


if __name__ == "__main__":
    r, sub = densort_rate()
    print(
        f"Python batch call Simulation.run, thesis scenario, CT+PID+VS, {sub} RK4 sub-steps: "
        f"median {r:.0f}x real time; target >= 100x: {'met' if r >= 100 else 'NOT met'}"
    )
    try:
        rr = rtb_rate(sub=sub)
        print(
            f"roboticstoolbox-python, same closed loop (rne + RK4 on accel): {rr:.2f}x real time; "
            f"densort / rtb = {r / rr:.0f}"
        )
    except ImportError as e:
        print(f"roboticstoolbox-python not importable here ({e}); no ratio")
