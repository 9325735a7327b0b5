"""The engine in-process, for notebooks, scripts and sweeps: no LCM, no network
namespace, no root.

    import densort
    eng = densort.Engine()                         # engine/thesis.yaml, virtual clock
    eng.move([45, 45, 135, 45, 45, 45], 2.0, degrees=True)   # runs the loop until the move is done
    eng.run(1.0)                                   # one more second of engine time
    log = eng.log()                                # every status sample: {field: array}
    eng.estop()

It is the engine of densort-engine — the same C++ Engine, real-time Loop and
Gate (cpp/src/io/local_engine.hpp) — with one local client in place of LCM:
every request is encoded as the LCM message it would be and goes through the
same checks (size, MAC, replay, authority, the engine's validation), and is
answered by the same replies. A refusal raises :class:`densort.Refused` with
the engine's reason code. Status fields are named as in status_t
(lcm_types/densort/status_t.lcm). Units: radians, unless ``degrees=True``.

Clocks: ``"virtual"`` (default) runs cycles on the calling thread, as fast as
the machine allows, bit for bit repeatable; ``"wall"`` runs the 1 kHz loop on a
thread of its own, as the process does.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Sequence, Union

import numpy as np

from densort import _core
from densort.control.reasons import COMMANDS, CONTROLLERS, STATES, Refused
from densort.errors import ConfigError, MissingFileError, WaitTimeout
from densort.model.data import data_path


def _resolve(config) -> str:
    p = Path(str(config))
    if p.exists():
        return str(p)
    q = data_path(str(config))
    if q.exists():
        return str(q)
    raise MissingFileError(f"engine config {config}: no such file (nor in densort's data folder)")


class Engine:
    """densort-engine in this process (see the module docstring).

    config: an engine config file (a path, or a name in densort's data folder,
    e.g. ``"engine/thesis.yaml"``); scenario: another scenario file for its
    plant and model; clock: ``"virtual"`` or ``"wall"``; drive: override the
    config's drive (``"sim"`` runs a stream or b-CAP config on the simulated
    plant)."""

    def __init__(
        self,
        config: Union[str, Path] = "engine/thesis.yaml",
        clock: str = "virtual",
        scenario: Optional[Union[str, Path]] = None,
        realtime: bool = False,
        drive: str = "",
    ):
        self._e = _core.LocalEngine(
            _resolve(config), clock, realtime, "" if scenario is None else _resolve(scenario), drive
        )
        self._chunks: List[Dict[str, np.ndarray]] = []
        self.dof = self._e.dof
        self.dt = self._e.dt
        self.clock = clock

    # ---------------------------------------------------------------- running
    def run(self, seconds: float) -> Engine:
        """Run the loop for `seconds` of engine time (virtual), or wait that long (wall)."""
        self._e.step(int(round(seconds / self.dt)))
        self._collect()
        return self

    def _collect(self):
        d = self._e.take_status()
        if len(d["cycle"]):
            self._chunks.append(d)

    def status(self) -> Dict[str, np.ndarray]:
        """The latest status sample: {field: value} (per-joint fields as arrays)."""
        self._collect()
        d = self._e.latest()
        return {k: (v[0] if len(v) else v) for k, v in d.items()}

    def log(self, clear: bool = False) -> Dict[str, np.ndarray]:
        """Every status sample since the start (or the last clear): {field: array}."""
        self._collect()
        if not self._chunks:
            return {}
        out = {k: np.concatenate([c[k] for c in self._chunks]) for k in self._chunks[0]}
        if clear:
            self._chunks = []
        return out

    def _answer(self, seq: int, what: str, max_cycles: int = 1000):
        r = self._e.reply(seq, max_cycles)
        self._collect()
        if r is None:
            raise WaitTimeout(f"{what}: no reply from the in-process engine within {max_cycles} cycles")
        if r["result"] != 0:
            raise Refused(what, r["result"])
        return r

    # ---------------------------------------------------------------- requests
    def move(self, q: Sequence[float], duration: float, degrees: bool = False, wait: bool = True):
        """A quintic move to q over `duration` s (lengthened where the joint limits need it).
        With wait: runs the loop until the move is done; returns the reply."""
        qa = np.asarray(q, float)
        if degrees:
            qa = np.radians(qa)
        if qa.shape != (self.dof,):
            raise ConfigError(f"q: expected {self.dof} joint angles, got shape {qa.shape}")
        r = self._answer(self._e.setpoint(qa, float(duration)), "setpoint")
        if wait:
            self._until(
                lambda s: s["last_setpoint_seq"] == r["seq"] and not s["moving"],
                r["duration"] + 5.0,
                "the end of the move",
            )
        return r

    def _until(self, pred, seconds: float, what: str):
        for _ in range(int(seconds / self.dt) + 1):
            s = self._e.latest()
            if len(s["cycle"]) and pred({k: v[0] for k, v in s.items()}):
                self._collect()
                return
            self._e.step(1)
        self._collect()
        raise WaitTimeout(f"{what}: not seen within {seconds:.1f} s of engine time")

    def select_controller(self, name_or_id):
        cid = CONTROLLERS[name_or_id] if isinstance(name_or_id, str) else int(name_or_id)
        return self._answer(self._e.command(COMMANDS["select_controller"], cid), "select_controller")

    def set_gains(self, pid=None, vs=None, force: bool = False, file: Optional[str] = None):
        """PID / VS gains (densort._core.PidGains / VsGains, or a gains file)."""
        if file is not None:
            pid, vs, force = _core.load_gains(str(file))
        if pid is None or vs is None:
            raise ConfigError("set_gains needs pid and vs, or file=")
        return self._answer(self._e.gains(pid, vs, bool(force)), "gains")

    def hold(self):
        return self._answer(self._e.stop(False), "hold")

    def estop(self):
        return self._answer(self._e.stop(True), "estop")

    def resume(self):
        return self._answer(self._e.command(COMMANDS["resume"]), "resume")

    def reset(self):
        return self._answer(self._e.command(COMMANDS["reset"]), "reset")

    def load_network(self, path):
        return self._answer(self._e.network(str(Path(path).resolve())), "network", 5000)

    @property
    def state(self) -> str:
        return STATES.get(int(self.status()["state"]), "?")

    def close(self):
        """The final safe stop (FAULT 25) and the end of the loop."""
        self._e.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        s = self.status()
        return (
            f"densort.Engine(clock={self.clock!r}, dof={self.dof}, cycle={int(s.get('cycle', -1))}, "
            f"state={STATES.get(int(s.get('state', 0)), '?')})"
        )
