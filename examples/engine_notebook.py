# %% [markdown]
# # The engine in a notebook: a move, a gain change, an ESTOP
#
# densort's real engine (the C++ Engine, its supervisor and the same request
# checks as over LCM; docs/engine.md) runs in this process on the simulated
# VP6242, on a virtual clock: no LCM, no network namespace, no root. Each cell
# runs as-is in Jupyter (`# %%` cells) or as a script:
#
#     .venv/bin/python examples/engine_notebook.py [OUT_DIR]
#
# It writes OUT_DIR/engine_notebook.png and prints what happened; the test
# tests/python/test_examples.py runs it and checks both.

# %%
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

import densort
from densort import _core

out_dir = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
out_dir.mkdir(parents=True, exist_ok=True)

# %% [markdown]
# ## 1. Start the engine and move
# `engine/thesis.yaml`: the dissertation's scenario (ch. 7), whose controller
# model is 15-20 % off the plant on purpose, with CT + PID (eq. 3.5). The move is
# a quintic (§2.4) of 2 s; `move` runs the loop until it is done.
eng = densort.Engine("engine/thesis.yaml")
print(eng)
target = [30, 20, 110, 10, 30, 0]  # degrees
home = [0, 0, 90, 0, 0, 0]


def peak_error(log):
    return np.degrees(np.abs(log["q"] - log["q_ref"])).max(axis=0)


eng.log(clear=True)
eng.move(target, 2.0, degrees=True)
ct_pid = peak_error(eng.log())
print(f"CT + PID:      peak |q - q_ref| per joint {ct_pid.round(2)} deg")

# %% [markdown]
# Switch to CT + PID + VS (the certified variable-structure term, docs/lmi.md).
# The engine cross-fades from one law to the other and hands over what CT +
# PID's integral holds (docs/engine.md, "Switching laws and gains"); a second
# later the lag CT + PID left is gone, and the same move back tracks far better.
eng.select_controller("ctpid_vs")
eng.run(1.0)
print(
    f"1 s after the switch: |q - q_ref| max {np.degrees(np.abs(eng.status()['q'] - eng.status()['q_ref'])).max():.2f} deg"
)
eng.log(clear=True)
eng.move(home, 2.0, degrees=True)
ct_pid_vs = peak_error(eng.log())
print(f"CT + PID + VS: peak |q - q_ref| per joint {ct_pid_vs.round(2)} deg")

# %% [markdown]
# ## 2. Change the gains while the arm moves
# Softer PID gains (kp, kv / 4), the VS gains as they were: the engine checks
# Routh's condition (3.21) and cross-fades from the old gains to the new ones.
pid, vs, _ = _core.load_gains(str(densort.data_path("gains/certified.yaml")))
soft = _core.PidGains(np.asarray(pid.kp) / 4, np.asarray(pid.kv) / 4, np.asarray(pid.ki) / 4)
eng.move(target, 2.0, degrees=True, wait=False)
eng.run(0.5)
eng.set_gains(soft, vs)
eng.run(1.0)

# %% [markdown]
# ## 3. ESTOP mid-move
# The stop path has no queue (docs/engine.md, "Stops"): the arm is held on the
# next cycle and the supervisor latches FAULT until RESET.
eng.move(home, 2.0, degrees=True, wait=False)
eng.run(0.8)
eng.estop()
eng.run(0.5)
print(f"after ESTOP: state {eng.state}, fault {int(eng.status()['fault_code'])}")
log = eng.log()  # since the controller switch
eng.close()

# %% [markdown]
# ## 4. Plot
t = log["cycle"] * eng.dt
e_deg = np.degrees(log["q"] - log["q_ref"])
fig = Figure(figsize=(9, 6))
ax = fig.subplots(3, 1, sharex=True)
ax[0].plot(t, np.degrees(log["q"]))
ax[0].set_ylabel("q [deg]")
ax[1].plot(t, e_deg)
ax[1].set_ylabel("q - q_ref [deg]")
ax[2].plot(t, log["state"], "k")
ax[2].set_ylabel("supervisor state")
ax[2].set_xlabel("engine time [s]")
for a in ax:
    a.grid(alpha=0.3)
fig.suptitle("densort.Engine, CT + PID + VS: a move, softer gains mid-move, ESTOP mid-move")
fig.tight_layout()
png = out_dir / "engine_notebook.png"
fig.savefig(png, dpi=80)
print(f"wrote {png}: {len(t)} cycles")
