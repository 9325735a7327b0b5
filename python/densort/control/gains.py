"""The shipped gains files and the variable-structure law's boundary layers (docs/lmi.md,
docs/experiments.md). A gains file is read by ``_core.load_gains`` into (PidGains, VsGains,
force); the names here are in densort's data folder (densort.model.data_path)."""

from __future__ import annotations

__all__ = ["APP_E_LAYER", "BOUNDARY_LAYER", "CERTIFIED_GAINS", "IDENT_GAINS", "THESIS_GAINS"]

CERTIFIED_GAINS = "gains/certified.yaml"  # the certified VS law (VS term inside M_hat), `densort lmi design`
THESIS_GAINS = "gains/thesis.yaml"  # the dissertation's gains (§7.2, the VS term added to the torque)
IDENT_GAINS = "gains/ident.yaml"  # CT + PID stiff enough for a fast excitation (the file says why)

BOUNDARY_LAYER = 0.2  # delta of sgn(x) ~ x / (|x| + delta) for every VS run but app_e (docs/experiments.md)
APP_E_LAYER = 1e-13  # App. E's delta
