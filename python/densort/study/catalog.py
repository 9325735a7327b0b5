"""The dissertation's experiments by name (docs/experiments.md): each one's law, move
duration, VS law variant and boundary layer, and the hardware figures the dissertation
reported for it. densort.study.experiments runs them."""

from __future__ import annotations

import dataclasses
from typing import Dict, Optional

from densort.control.gains import APP_E_LAYER, BOUNDARY_LAYER

__all__ = ["EXPERIMENTS", "THESIS_NUMBERS", "Experiment"]

# Dissertation's reported hardware figures, for the side-by-side tables.
THESIS_NUMBERS = {
    "ct_open_loop": "error grows past 60° on joint 6 within the 10 s trajectory (Figs. 3.2–3.5)",
    "ct_open_loop_no_error": "exact model, no initial error: the arm follows the trajectory (§3.2)",
    "ctpid_2s": "peaks ≈ 7.5° (joints 1, 3), ≈ 10° (joints 4–6); joints 2, 4–6 settle > 20 s (Fig. 7.2)",
    "ctpid_10s": "peaks ≈ 7.5°; joints 2, 4, 5, 6 not settled 30 s after the move (Fig. 7.3)",
    "ctpid_vs_2s": "every peak < 2.5°, settling < 2.5 s (Fig. 7.5)",
    "ctpid_vs_10s": "every peak < 1° (Fig. 7.6)",
    "ctpid_vs_thesis_2s": "every peak < 2.5°, settling < 2.5 s (Fig. 7.5)",
    "ctpid_vs_thesis_10s": "every peak < 1° (Fig. 7.6)",
    "ctpid_vs_app_e_2s": "every peak < 2.5°, settling < 2.5 s (Fig. 7.5)",
    "ctpid_vs_app_e_10s": "every peak < 1° (Fig. 7.6)",
    "nn_vs_2s": "joints 4, 6 peak < 3°, others < 1.5° (Fig. 7.14)",
    "nn_vs_10s": "every peak < 1° (Fig. 7.15)",
}


@dataclasses.dataclass
class Experiment:
    name: str
    controller: str  # "ct", "ctpid", "ctpid_vs", "nn_vs"
    move_s: float
    title: str
    law: str = ""  # VS runs: "certified" (gains/certified.yaml) or "thesis" (gains/thesis.yaml, sized beta)
    boundary_layer: Optional[float] = None  # None: the gains file's (certified) or BOUNDARY_LAYER (thesis)
    open_loop_error: Optional[float] = None  # open loop: initial error [deg] (the exact scenario)
    chattering: bool = False  # delta = 1e-13: metrics reproduce only to TOLERANCE_CHATTERING
    half_step: bool = True  # laws 1-4 evaluate the model half a period ahead (False: the textbook law)


EXPERIMENTS: Dict[str, Experiment] = {
    e.name: e
    for e in [
        Experiment(
            "ct_open_loop",
            "ct",
            10.0,
            "Open-loop computed torque (3.1), exact model, 1° initial error, 10 s move",
            open_loop_error=1.0,
        ),
        Experiment(
            "ct_open_loop_no_error",
            "ct",
            10.0,
            "Open-loop computed torque (3.1), exact model, no initial error, 10 s move",
            open_loop_error=0.0,
        ),
        Experiment("ctpid_2s", "ctpid", 2.0, "Computed torque + PID (3.5), 2 s moves"),
        Experiment("ctpid_10s", "ctpid", 10.0, "Computed torque + PID (3.5), 10 s moves"),
        Experiment(
            "ctpid_vs_2s",
            "ctpid_vs",
            2.0,
            "CT + PID + VS, certified law (VS term inside M_hat), 2 s moves",
            law="certified",
        ),
        Experiment(
            "ctpid_vs_10s",
            "ctpid_vs",
            10.0,
            "CT + PID + VS, certified law (VS term inside M_hat), 10 s moves",
            law="certified",
        ),
        Experiment(
            "ctpid_vs_thesis_2s",
            "ctpid_vs",
            2.0,
            f"CT + PID + VS, the dissertation's law (§7.2, torque), δ = {BOUNDARY_LAYER}, 2 s moves",
            law="thesis",
        ),
        Experiment(
            "ctpid_vs_thesis_10s",
            "ctpid_vs",
            10.0,
            f"CT + PID + VS, the dissertation's law (§7.2, torque), δ = {BOUNDARY_LAYER}, 10 s moves",
            law="thesis",
        ),
        Experiment(
            "ctpid_vs_app_e_2s",
            "ctpid_vs",
            2.0,
            "CT + PID + VS, the dissertation's law, δ = 1e-13 (App. E), 2 s moves",
            law="thesis",
            boundary_layer=APP_E_LAYER,
            chattering=True,
        ),
        Experiment(
            "ctpid_vs_app_e_10s",
            "ctpid_vs",
            10.0,
            "CT + PID + VS, the dissertation's law, δ = 1e-13 (App. E), 10 s moves",
            law="thesis",
            boundary_layer=APP_E_LAYER,
            chattering=True,
        ),
        Experiment("nn_vs_2s", "nn_vs", 2.0, "Neural network + VS (§7.3), 2 s moves", law="thesis"),
        Experiment("nn_vs_10s", "nn_vs", 10.0, "Neural network + VS (§7.3), 10 s moves", law="thesis"),
    ]
}
