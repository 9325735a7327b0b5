"""``densort plot LOG.lcmlog --html``: one self-contained HTML page for a run
(docs/dashboard.md): the figures (densort.plots, embedded as PNG), the tracking
metrics per joint (densort.experiments.metrics, the same definitions as
docs/experiments.md), the supervisor events (state changes, faults, refusals),
the loop timing, and the engine's config and the versions.

The log carries no config file: the engine config is shown when given
(``--config``); what the log does tell (instance, authentication, drive,
controllers, real-time scheduling, clock) is always shown.
"""

from __future__ import annotations

import base64
import html
import platform
import tempfile
from pathlib import Path
from typing import List, Optional

import numpy as np

from densort.errors import ConfigError


def move_windows(st: dict) -> list:
    """[(start, end, hold_end)] in seconds from the first status, from the
    status' `moving` flag: a move from its first moving cycle to its last, held
    until the next move starts (or the log ends)."""
    t = (st["utime"] - st["utime"][0]) * 1e-6
    moving = np.asarray(st["moving"]).astype(bool)
    edges = np.diff(moving.astype(int))
    starts = [int(i) for i in np.nonzero(edges == 1)[0] + 1]
    ends = [int(i) for i in np.nonzero(edges == -1)[0] + 1]
    if moving[0]:
        starts.insert(0, 0)
    if moving[-1]:
        ends.append(len(t) - 1)
    out = []
    for i, (a, b) in enumerate(zip(starts, ends)):
        hold_end = t[starts[i + 1]] if i + 1 < len(starts) else t[-1]
        out.append((float(t[a]), float(t[b]), float(hold_end)))
    return out


def run_metrics(st: dict) -> List[dict]:
    """Per joint metrics of a logged run (experiments.metrics on the status stream)."""
    from densort.sim.tracking import metrics

    t = (st["utime"] - st["utime"][0]) * 1e-6
    return metrics({"t": t, "q": st["q"], "q_ref": st["q_ref"], "tau_cmd": st["tau_cmd"], "windows": move_windows(st)})


def supervisor_events(st: dict) -> List[dict]:
    """State changes (with the fault's reason) and refusals, in cycle order: the
    same events as the MCAP file's /densort/events (densort.export)."""
    from densort.link.export import StatusEncoder

    enc = StatusEncoder()

    class Row:
        pass

    out = []
    t0 = st["utime"][0]
    for i in range(len(st["cycle"])):
        r = Row()
        for f in ("utime", "cycle", "state", "fault_code", "refusals", "last_refusal"):
            setattr(r, f, st[f][i])
        for ev in enc.events(r):
            ev["t"] = (int(st["utime"][i]) - int(t0)) * 1e-6
            out.append(ev)
    return out


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<figure><img alt="{html.escape(path.stem)}" src="data:image/png;base64,{data}"><figcaption>{html.escape(path.name)}</figcaption></figure>'


def _table(head, rows) -> str:
    """A table; head None: a key-value table (the first column as row headers)."""
    if head is None:
        b = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>" for k, v in rows)
        return f"<table><tbody>{b}</tbody></table>"
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in head)
    b = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{b}</tbody></table>"


def _num(x: float, p: int) -> str:
    if x == float("inf"):
        return "∞ (not settled)"
    return "–" if not np.isfinite(x) else f"{x:.{p}f}"


def _versions() -> List[tuple]:
    from densort._version import __version__

    rows = [("densort", __version__), ("python", platform.python_version()), ("platform", platform.platform())]
    for mod in ("numpy", "matplotlib", "lcm"):
        try:
            from importlib.metadata import version

            rows.append((mod, version(mod)))
        except Exception:
            rows.append((mod, "not installed"))
    return rows


def write_html(log_path, out_path, config: Optional[str] = None, title: Optional[str] = None) -> Path:
    """Write the report; returns its path."""
    from densort.control.reasons import CONTROLLER_NAMES, DRIVES, STATES
    from densort.link.logs import read_log
    from densort.viz.plots import plot_status

    log_path, out_path = Path(log_path), Path(out_path)
    log = read_log(log_path)
    if "DENSORT_STATUS" not in log:
        raise ConfigError(
            f"{log_path}: no DENSORT_STATUS messages in the log "
            f"(channels seen: {', '.join(sorted(log.skipped)) or 'none'})"
        )
    st = log["DENSORT_STATUS"]
    title = title or log_path.name
    with tempfile.TemporaryDirectory(prefix="densort-report-") as tmp:
        figures = "".join(_img(p) for p in plot_status(st, tmp, title=title))
    cyc = st["cycle"]
    missing = int(np.clip(np.diff(cyc) - 1, 0, None).sum())
    dur = (st["utime"][-1] - st["utime"][0]) * 1e-6
    run_rows = [
        ("log", str(log_path)),
        ("status messages", len(cyc)),
        ("cycles", f"{int(cyc[0])} … {int(cyc[-1])} ({missing} missing in the log)"),
        ("duration", f"{dur:.3f} s"),
        ("engine instance(s)", ", ".join(str(int(i)) for i in np.unique(st["instance"]))),
        ("authenticated", "yes" if np.all(st["authenticated"]) else "NO (--insecure)"),
        ("drive", ", ".join(DRIVES.get(int(d), str(d)) for d in np.unique(st["drive"]))),
        ("controllers", ", ".join(CONTROLLER_NAMES.get(int(c), str(c)) for c in np.unique(st["controller"]))),
        ("final state", STATES.get(int(st["state"][-1]), str(st["state"][-1]))),
    ]
    tm = log.get("DENSORT_TIMING")
    timing = ""
    if tm is not None and len(tm["cycles"]):
        i = -1
        run_rows.append(
            (
                "scheduling",
                ("SCHED_FIFO + mlockall" if tm["realtime"][i] else "normal")
                + (", virtual clock" if tm["virtual_clock"][i] else ", wall clock"),
            )
        )
        timing = _table(
            [
                "cycles",
                "overruns",
                "status dropped",
                "wake p50 [us]",
                "wake p99 [us]",
                "wake p99.9 [us]",
                "wake max [us]",
                "compute p50 [us]",
                "compute p99 [us]",
                "compute max [us]",
            ],
            [
                [int(tm["cycles"][i]), int(tm["overruns"][i]), int(tm["status_dropped"][i])]
                + [
                    f"{tm[k][i]:.1f}"
                    for k in (
                        "wake_p50_us",
                        "wake_p99_us",
                        "wake_p999_us",
                        "wake_max_us",
                        "compute_p50_us",
                        "compute_p99_us",
                        "compute_max_us",
                    )
                ]
            ],
        )
    else:
        timing = "<p>No DENSORT_TIMING messages in the log.</p>"
    metrics = run_metrics(st)
    mtable = _table(
        ["joint", "peak |e| [deg]", "RMS e [deg]", "settling to 0.1° [s]", "peak |tau| [N m]", "chatter [N m]"],
        [
            [
                m["joint"],
                f"{m['peak_deg']:.3f}",
                f"{m['rms_deg']:.3f}",
                _num(m["settling_s"], 2),
                f"{m['peak_tau_Nm']:.2f}",
                _num(m["chatter_Nm"], 3),
            ]
            for m in metrics
        ],
    )
    events = supervisor_events(st)
    etable = (
        _table(
            ["t [s]", "cycle", "kind", "event"], [[f"{e['t']:.3f}", e["cycle"], e["kind"], e["text"]] for e in events]
        )
        if events
        else "<p>No state changes or refusals.</p>"
    )
    cfg = (
        "<p>Not given (<code>densort plot LOG --html --config FILE</code> includes it; the log does not carry it).</p>"
    )
    if config is not None:
        cfg = f"<p>{html.escape(str(config))}</p><pre>{html.escape(Path(config).read_text())}</pre>"
    warn = "".join(f"<p class=warn>{html.escape(e)}</p>" for e in log.errors)
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)} – densort run report</title>
<style>
body {{ font: 14px/1.4 system-ui, sans-serif; max-width: 1150px; margin: 20px auto; padding: 0 16px; color: #1d2330; }}
table {{ border-collapse: collapse; margin: 6px 0 18px; font-variant-numeric: tabular-nums; }}
th, td {{ border: 1px solid #dde1e7; padding: 3px 8px; text-align: left; }} th {{ background: #f3f4f6; }}
figure {{ margin: 10px 0; }} img {{ max-width: 100%; }} figcaption {{ color: #6b7280; font-size: 12px; }}
pre {{ background: #f6f7f9; padding: 8px; overflow: auto; }} .warn {{ color: #b91c1c; }}
</style></head><body>
<h1>{html.escape(title)}</h1>
{warn}
<h2>Run</h2>{_table(None, run_rows)}
<h2>Tracking metrics</h2>
<p>Per joint: peak and RMS tracking error, settling to 0.1° after each move's end (the worst move),
peak torque, torque chatter in the holds from 1 s after a move's end (docs/experiments.md; – where no hold is that
long). Moves are found from the status' <code>moving</code> flag.</p>
{mtable}
<h2>Supervisor events</h2>{etable}
<h2>Loop timing</h2><p>The engine's last timing message (cumulative since it started).</p>{timing}
<h2>Figures</h2>{figures}
<h2>Engine config</h2>{cfg}
<h2>Versions</h2>{_table(None, _versions())}
</body></html>
"""
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(page)
    return out_path
