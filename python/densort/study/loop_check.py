"""The certificate checked along the experiments' closed loops (docs/lmi.md, "Checked along
the loop"): densort.design.lyapunov's check on the logs of the certified 2 s moves and of
the dissertation's law, and the certified reaching run, as a markdown table and a figure."""

from __future__ import annotations

from typing import Dict, List, Optional

import numpy as np

from densort.control.gains import BOUNDARY_LAYER, CERTIFIED_GAINS
from densort.design import lmi
from densort.design.lyapunov import check, figure, joint_blocks, reaching_run, thesis_lyapunov
from densort.model.data import data_path
from densort.study.catalog import EXPERIMENTS

__all__ = ["report"]


def report(
    logs: Dict[str, dict],
    betas: Dict[str, np.ndarray],
    scenario: str,
    figure_path=None,
    gains_file: Optional[str] = None,
) -> List[str]:
    """The check on the experiments' logs (certified 2 s moves; the dissertation's law
    with delta = 0.2 and with App. E's 1e-13) and the certified reaching run, as a
    markdown table; the figure if a path is given."""
    gains_file = gains_file or str(data_path(CERTIFIED_GAINS))
    cf = lmi.read_certificate(gains_file)
    n = len(cf.kp)
    checks, titles = [], []
    md = [
        "## Lyapunov check along the closed loop (docs/lmi.md)",
        "",
        "V_i = x_i^T P_i x_i from the plant's true state; 'claimed' = cycle pairs where the law's argument says V_i "
        "decreases; 'rose' = of those, V_i increased; 'outside' = cycle pairs outside the layer.",
        "",
        "| run | claimed | rose (largest rise in a cycle, of the run's largest V) | outside the layer | rose outside the layer |",
        "|---|---|---|---|---|",
    ]
    for name in ("ctpid_vs_2s", "ctpid_vs_thesis_2s", "ctpid_vs_app_e_2s"):
        if name not in logs:
            continue
        ex = EXPERIMENTS[name]
        if ex.law == "certified":
            chk = check(
                logs[name],
                joint_blocks(cf.P, n),
                lmi.joint_rows(cf.F, n),
                cf.beta,
                cf.boundary_layer,
                "model",
                scenario,
                cf.robust["layer_ystar"],
            )
        else:
            chk = check(
                logs[name],
                thesis_lyapunov(n=n),
                np.tile([1.73, 2.05, 0.90], (n, 1)),
                betas[name],
                ex.boundary_layer or BOUNDARY_LAYER,
                "torque",
                scenario,
            )
        sm = chk.summary()
        md.append(
            f"| {name} | {int(sm['claimed'].sum())} | {int(sm['violations'].sum())} "
            f"({sm['largest_rise'].max():.2g}) | "
            f"{int(sm['outside'].sum())} | {int(sm['violations_outside'].sum())} |"
        )
        checks.append(chk)
        titles.append(f"{name}: V_i, 2 s moves")
    rr = reaching_run(scenario, gains_file)
    sm = rr.check.summary()
    md.append(
        f"| certified law, 5° initial error, 1 s | {int(sm['claimed'].sum())} | {int(sm['violations'].sum())} "
        f"({sm['largest_rise'].max():.2g}) | "
        f"{int(sm['outside'].sum())} | {int(sm['violations_outside'].sum())} |"
    )
    md += [
        "",
        "Certified law, 5° initial error on every joint: the sliding variable enters the layer "
        f"|Y| < {rr.ystar[0]:.3g} after {np.round(rr.t_reached * 1e3, 1).tolist()} ms "
        f"(the certificate's bound: {np.round(rr.t_predicted, 3).tolist()} s) and does not leave it "
        f"({int(rr.left_after.sum())} samples outside afterwards); |tau - tau_hat| exceeded the file's bound "
        f"on {rr.eta_exceeded.tolist()} cycles of the transient.",
        "",
    ]
    if figure_path is not None:
        figure(figure_path, checks, titles, rr)
        md.append(f"![lyapunov]({figure_path.name})\n")
    return md
