"""Identification of the arm's dynamics: from an excitation run to an
identified model that ``densort.load_robot`` and the engine load unchanged.

The method (docs/identification.md has the references and figures):

1. **Regressor.** tau = Y(q, qd, qdd) pi, 13 standard parameters per joint
   ``[m, hx, hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz, Ia, fv, fc]`` (densort::Regressor,
   from densort's own Newton-Euler recursion).
2. **Base parameters** (:func:`base_parameters`): Gautier's numerical method — QR
   with column pivoting of Y stacked over random states, the rank from the
   diagonal of R, and beta = K pi with K = [1, R1^-1 R2] P^T.
3. **Excitation** (:func:`design_excitation`): Swevers' periodic Fourier series,
   at rest at every period's ends, optimised (SLSQP) for the condition number of
   the base regressor, within position, velocity, acceleration and torque (by the
   current model) limits with a margin.
4. **Data** (:func:`read_run`, :func:`process`): the engine log (lcm-logger file of
   DENSORT_STATUS); torque from a measured-current field when the log has one
   (tau = G Kt i), else the commanded torque; zero-phase Butterworth filtering
   (scipy.signal.filtfilt) of q and tau alike at a documented cut-off,
   differentiation of the filtered q, decimation, averaging over periods.
5. **Estimation** (:func:`estimate`): OLS, weighted LS (each joint weighted by its
   torque noise, estimated from the spread over periods, Swevers et al. 1997), and
   the physically consistent SDP (every link's pseudo-inertia PSD, Wensing, Kim &
   Slotine 2017; friction and rotor inertia >= 0) in cvxpy + Clarabel.
6. **Output** (:func:`write_model`): an identified URDF, a drive file, a scenario
   and an engine config; :func:`validate` reports R and RMS on a held-out run.

Needs the ``lmi`` extra (scipy, cvxpy, clarabel); figures need matplotlib.

The modules, in the order they import each other: parameters (constants, IdentError, the
base parameters), excitation, runs, processing, estimation, report."""

from __future__ import annotations

from densort.ident.estimation import (
    Fit,
    estimate,
    fit,
    predict,
    regressor_matrix,
    torque_metrics,
    validate,
)
from densort.ident.excitation import (
    Excitation,
    design_excitation,
)
from densort.ident.parameters import (
    COULOMB_CUTOFF_HZ,
    COULOMB_SMOOTHING,
    CUTOFF_HZ,
    DECIMATE,
    DEG,
    FILTER_ORDER,
    LINK_NAMES,
    MAX_CONDITION,
    NP,
    BaseParameters,
    IdentError,
    base_parameters,
    parameter_names,
    robot_fingerprint,
    standard_parameters,
)
from densort.ident.processing import (
    COULOMB_SUBSAMPLES,
    Data,
    process,
)
from densort.ident.report import (
    compare_control,
    drive_text,
    engine_config,
    fit_report,
    parameter_errors,
    plot_control,
    plot_excitation,
    plot_validation,
    significant_parameters,
    true_base_parameters,
    urdf_text,
    write_model,
)
from densort.ident.runs import (
    CATCH_UP_SPEED,
    CURRENT_FIELDS,
    MAX_BRIDGE,
    MAX_CATCH_UP_CYCLES,
    MAX_SLIP_SHARE,
    MAX_STAMP_OFFSET,
    STAMP_GUARD,
    STAMP_OUTLIER_US,
    Run,
    catch_up_cycles,
    read_run,
    run_from_status,
    run_in_process,
    status_from_simulation,
    write_status_log,
)

__all__ = [
    "CATCH_UP_SPEED",
    "COULOMB_CUTOFF_HZ",
    "COULOMB_SMOOTHING",
    "COULOMB_SUBSAMPLES",
    "CURRENT_FIELDS",
    "CUTOFF_HZ",
    "DECIMATE",
    "DEG",
    "FILTER_ORDER",
    "LINK_NAMES",
    "MAX_BRIDGE",
    "MAX_CATCH_UP_CYCLES",
    "MAX_CONDITION",
    "MAX_SLIP_SHARE",
    "MAX_STAMP_OFFSET",
    "NP",
    "STAMP_GUARD",
    "STAMP_OUTLIER_US",
    "BaseParameters",
    "Data",
    "Excitation",
    "Fit",
    "IdentError",
    "Run",
    "base_parameters",
    "catch_up_cycles",
    "compare_control",
    "design_excitation",
    "drive_text",
    "engine_config",
    "estimate",
    "fit",
    "fit_report",
    "parameter_errors",
    "parameter_names",
    "plot_control",
    "plot_excitation",
    "plot_validation",
    "predict",
    "process",
    "read_run",
    "regressor_matrix",
    "robot_fingerprint",
    "run_from_status",
    "run_in_process",
    "significant_parameters",
    "standard_parameters",
    "status_from_simulation",
    "torque_metrics",
    "true_base_parameters",
    "urdf_text",
    "validate",
    "write_model",
    "write_status_log",
]
