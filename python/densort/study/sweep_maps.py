"""Robustness maps of a sweep's table (docs/sweeps.md): PNG figures and a short
Markdown summary.

- the distribution of the peak error per controller (the largest joint's peak
  |e| of each run, empirical CDF on a log axis, the bound marked);
- the fraction of runs within the bounds (peak error, settling time, no fault,
  every move done), with a 95 % Wilson interval;
- the sensitivity of the peak error to each uncertain parameter: Spearman's
  rank correlation over the runs of each controller (a monotone measure, no
  model assumed), as a heat map;
- the worst cases: the runs with the largest peak error, with their run ids
  for ``densort sweep replay``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Dict, List

import numpy as np

from densort._figures import figures

WORST = 5


def wilson(k: int, n: int, z: float = 1.96):
    """95 % Wilson score interval of a proportion k / n."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def parameter_columns(cols: List[str]) -> List[str]:
    """The uncertain parameters' columns of a table (those that vary are kept by the caller)."""
    keep = []
    for c in cols:
        if c.startswith(("mass_scale_", "friction_scale_", "payload_com_")) or c in (
            "payload_mass",
            "delay_cycles",
            "encoder_noise_counts",
            "current_noise_A",
        ):
            keep.append(c)
    return keep


def summarise(table, spec) -> Dict[str, dict]:
    """Per controller: runs, within bounds (count, fraction, interval), peak error
    percentiles, faults, chatter median, sensitivities, worst runs."""
    from scipy.stats import spearmanr

    d = table.to_pydict()
    ctrl = np.asarray(d["controller"])
    params = [c for c in parameter_columns(list(d)) if np.ptp(np.asarray(d[c], float)) > 0]
    out = {}
    for c in [x["name"] for x in spec.controllers]:
        m = ctrl == c
        n = int(m.sum())
        if n == 0:
            continue
        faults = np.asarray(d["fault_code"], int)[m]
        # a run that faulted (the supervisor stopped it, possibly before its record began) is
        # beyond every bound, whatever error its record shows
        peak = np.where(faults != 0, np.inf, np.asarray(d["max_peak_deg"], float)[m])
        ok = np.asarray(d["within_bounds"], bool)[m]
        sens = {}
        for p in params:
            x = np.asarray(d[p], float)[m]
            if n >= 3 and np.ptp(x) > 0 and np.ptp(peak) > 0:
                r = spearmanr(x, peak).statistic
                sens[p] = float(r)
            else:
                sens[p] = math.nan
        order = np.argsort(-peak, kind="stable")[:WORST]
        worst = []
        for i in order:
            row = {k: d[k][int(np.nonzero(m)[0][i])] for k in d}
            worst.append(row)
        k = int(ok.sum())
        out[c] = {
            "runs": n,
            "within": k,
            "fraction": k / n,
            "interval": wilson(k, n),
            "peak_p50": float(np.percentile(peak, 50, method="inverted_cdf")),
            "peak_p95": float(np.percentile(peak, 95, method="inverted_cdf")),
            "peak_max": float(peak.max()),
            "faults": int((faults != 0).sum()),
            # over the runs that reached their holds (a run that faulted has no chatter: NaN)
            "chatter_median": float(np.nanmedian(ch))
            if np.isfinite(ch := np.asarray(d["chatter_Nm"], float)[m]).any()
            else math.nan,
            "sensitivity": sens,
            "worst": worst,
            "peaks": peak,
        }
    return out


def _figures(plt, s: Dict[str, dict], names: List[str], spec, bound: float, out: Path) -> List[str]:
    """peak_error.png, within_bounds.png and (with uncertain parameters) sensitivity.png; the parameters."""
    # 1. distribution of the peak error
    fig, ax = plt.subplots(figsize=(7, 4))
    for c in names:
        x = np.sort(np.maximum(s[c]["peaks"], 1e-4))
        ax.step(x, np.arange(1, len(x) + 1) / len(x), where="post", label=f"{c} ({s[c]['runs']} runs)")
    ax.axvline(bound, color="k", ls="--", lw=1, label=f"bound {bound:g}°")
    ax.set_xscale("log")
    ax.set_xlabel("largest joint peak |e| of a run [deg] (a faulted run counts as infinite)")
    ax.set_ylabel("fraction of runs ≤ x")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(f"sweep {spec.name}: peak tracking error")
    fig.tight_layout()
    fig.savefig(out / "peak_error.png", dpi=90)
    plt.close(fig)
    # 2. fraction within bounds
    fig, ax = plt.subplots(figsize=(6, 3.5))
    fr = [s[c]["fraction"] for c in names]
    lo = [s[c]["fraction"] - s[c]["interval"][0] for c in names]
    hi = [s[c]["interval"][1] - s[c]["fraction"] for c in names]
    ax.bar(names, fr, yerr=[lo, hi], capsize=4, color="C0")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("fraction of runs within the bounds")
    ax.set_title(f"peak ≤ {bound:g}°, settling ≤ {spec.bounds['settling_s']:g} s, no fault (95 % Wilson)", fontsize=9)
    for i, v in enumerate(fr):
        ax.text(i, v + 0.02, f"{100 * v:.1f} %", ha="center", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "within_bounds.png", dpi=90)
    plt.close(fig)
    # 3. sensitivity
    params = list(s[names[0]]["sensitivity"]) if names else []
    if params:
        M = np.array([[s[c]["sensitivity"].get(p, math.nan) for p in params] for c in names])
        fig, ax = plt.subplots(figsize=(max(6, 0.45 * len(params) + 2), 0.6 * len(names) + 2))
        im = ax.imshow(M, cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
        ax.set_xticks(range(len(params)), params, rotation=70, fontsize=7)
        ax.set_yticks(range(len(names)), names, fontsize=8)
        for i in range(len(names)):
            for j in range(len(params)):
                if np.isfinite(M[i, j]) and abs(M[i, j]) >= 0.2:
                    ax.text(j, i, f"{M[i, j]:.2f}", ha="center", va="center", fontsize=6)
        fig.colorbar(im, ax=ax, label="Spearman rank correlation with the peak error")
        ax.set_title("sensitivity of the peak error to each uncertain parameter", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / "sensitivity.png", dpi=90)
        plt.close(fig)
    return params


def write_maps(table, spec, out_dir) -> Path:
    """Figures (peak_error.png, within_bounds.png, sensitivity.png) and summary.md in out_dir."""
    plt = figures()

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    s = summarise(table, spec)
    names = list(s)
    bound = max(spec.bounds["peak_error_deg"])
    params = _figures(plt, s, names, spec, bound, out)
    # summary
    md = [
        f"# Robustness of sweep `{spec.name}`",
        "",
        f"{sum(s[c]['runs'] for c in names)} runs: {spec.scenarios} scenarios × {len(names)} controllers; "
        f"bounds: every joint's peak |e| ≤ {', '.join(f'{b:g}' for b in spec.bounds['peak_error_deg'])}°, "
        f"settling to {spec.bounds['settle_band_deg']:g}° within {spec.bounds['settling_s']:g} s of each move's end, "
        "no fault, every move done.",
        "",
        "| controller | runs | within the bounds | 95 % interval | peak p50 / p95 / max [deg] (fault: inf) | faults | "
        "median chatter [N m] |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in names:
        r = s[c]
        md.append(
            f"| {c} | {r['runs']} | {r['within']} ({100 * r['fraction']:.1f} %) | "
            f"{100 * r['interval'][0]:.1f}–{100 * r['interval'][1]:.1f} % | "
            f"{r['peak_p50']:.3g} / {r['peak_p95']:.3g} / {r['peak_max']:.3g} | {r['faults']} | "
            f"{r['chatter_median']:.3g} |"
        )
    md += ["", "![peak error](peak_error.png)", "", "![within bounds](within_bounds.png)", ""]
    if params:
        md += [
            "Sensitivity (Spearman's rank correlation of the peak error with each parameter; |ρ| ≥ 0.2 printed):",
            "",
            "![sensitivity](sensitivity.png)",
            "",
        ]
        for c in names:
            top = sorted(((abs(v), p, v) for p, v in s[c]["sensitivity"].items() if np.isfinite(v)), reverse=True)[:3]
            md.append(f"- {c}: " + ", ".join(f"{p} ρ = {v:+.2f}" for _, p, v in top))
        md.append("")
    md += [
        "Worst cases (replay with `densort sweep replay RUN_ID`):",
        "",
        "| run id | peak [deg] | settling [s] | fault | end state | payload [kg] | delay | mass scales |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in names:
        for w in s[c]["worst"]:
            ms = " ".join(f"{w[f'mass_scale_{j}']:.2f}" for j in range(1, 7))
            md.append(
                f"| `{w['run_id']}` | {w['max_peak_deg']:.3g} | {w['max_settling_s']:.3g} | {w['fault_code']} | "
                f"{w['end_state']} | {w['payload_mass']:.2f} | {w['delay_cycles']} | {ms} |"
            )
    p = out / "summary.md"
    p.write_text("\n".join(md) + "\n")
    return p
