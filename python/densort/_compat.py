"""The old module paths, kept for one release (docs/architecture.md, "Modules").

Until the layered layout the package was 30 flat modules; each old path is now a shim
that warns (DeprecationWarning naming the new path) and is the new module:
``import densort.lmi`` gives ``densort.design.lmi`` itself, so that patching or
reading it acts on the one module. Where an old module was split, the shim is a
module holding the names of every part (``MERGED``)."""

from __future__ import annotations

import importlib
import sys
import types
import warnings

__all__ = ["MERGED", "MOVED", "moved"]

# old module -> its new path
MOVED = {
    "densort.arm_view": "densort.model.kinematics",
    "densort.auth": "densort.link.auth",
    "densort.certified_vs": "densort.design.certified_vs",
    "densort.client": "densort.link.client",
    "densort.dashboard": "densort.viz.dashboard",
    "densort.demo": "densort.cli.demo",
    "densort.doctor": "densort.link.doctor",
    "densort.engine": "densort.sim.engine",
    "densort.experiments": "densort.study.experiments",
    "densort.export": "densort.link.export",
    "densort.foxglove_schemas": "densort.link.foxglove_schemas",
    "densort.lcm_tools": "densort.link.lcm_tools",
    "densort.live": "densort.link.live",
    "densort.lmi": "densort.design.lmi",
    "densort.logs": "densort.link.logs",
    "densort.lyapunov": "densort.design.lyapunov",
    "densort.plots": "densort.viz.plots",
    "densort.reasons": "densort.control.reasons",
    "densort.report": "densort.viz.model_report",
    "densort.run_report": "densort.viz.run_report",
    "densort.sweep": "densort.study.sweep",
    "densort.sweep_maps": "densort.study.sweep_maps",
    "densort.sweep_tune": "densort.study.sweep_tune",
    "densort.thesis_exact": "densort.study.thesis_exact",
    "densort.thesis_figures": "densort.study.thesis_figures",
    "densort.udpm": "densort.link.udpm",
}
# old modules that were split: the other modules that hold their names
MERGED = {
    "densort.experiments": (
        "densort.study.catalog",
        "densort.sim.lockstep",
        "densort.sim.tracking",
        "densort.sim.scenarios",
        "densort.control.trajectory",
        "densort.control.gains",
    ),
    "densort.lyapunov": ("densort.study.loop_check",),
    "densort.reasons": ("densort.control.laws",),
}


def moved(old: str, run: bool = False) -> None:
    """Make the shim module `old` the module that replaced it, with a DeprecationWarning;
    `run`: the shim was run as a script (``python -m densort.demo``): run the new module's main()."""
    new = MOVED[old]
    parts = MERGED.get(old, ())
    where = ", ".join((new, *parts))
    warnings.warn(f"{old} is deprecated: it moved to {where}", DeprecationWarning, stacklevel=2)
    module = importlib.import_module(new)
    if parts:
        shim = types.ModuleType(old, module.__doc__)
        for name in (*parts, new):  # the primary module's names win
            shim.__dict__.update(
                {k: v for k, v in vars(importlib.import_module(name)).items() if not k.startswith("__")}
            )
        shim.__dict__["__all__"] = sorted(k for k in shim.__dict__ if not k.startswith("_"))
        module = shim
    if run:
        sys.exit(module.main())
    sys.modules[old] = module
