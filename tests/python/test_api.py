"""The Python API: typed numpy signatures with batch
forms, tables and pickling of models and gains, shipped type stubs, enums
from the C++ tables, one model type, and no global matplotlib backend."""

import copy
import enum
import inspect
import pickle
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import densort
from densort import _core
from densort.control import reasons

REPO = Path(__file__).resolve().parents[2]


def _states(rng, model, N):
    lo, hi = model.q_min, model.q_max
    return (
        rng.uniform(lo, hi, (N, model.dof)),
        rng.uniform(-2, 2, (N, model.dof)),
        rng.uniform(-10, 10, (N, model.dof)),
    )


# ------------------------------------------------------------ typed signatures
def _signatures():
    """(qualified name, docstring) of every bound function and method; a
    pybind11 docstring starts with the signature."""
    out = []
    for name, obj in vars(_core).items():
        if inspect.isclass(obj):
            for attr, f in vars(obj).items():
                if callable(f) and getattr(f, "__doc__", None) and not attr.startswith("__"):
                    out.append((f"{name}.{attr}", f.__doc__))
        elif callable(obj) and obj.__doc__:
            out.append((name, obj.__doc__))
    return out


def test_no_bound_argument_is_typed_object():
    sigs = _signatures()
    assert len(sigs) > 60
    untyped = {n for n, doc in sigs if re.search(r"\w+: object\b", doc.splitlines()[0])}
    # only the deprecated forwarders of the old API take anything (*args, **kwargs)
    deprecated = {n for n, doc in sigs if "Deprecated: use densort.Dynamics(model)." in doc}
    assert len(deprecated) == 11 and untyped == deprecated
    inv = _core.Dynamics.inverse_dynamics.__doc__
    assert 'q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]' in inv
    assert '-> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]' in inv
    assert '"[m, n]"' in _core.Dynamics.inverse_dynamics_batch.__doc__


def test_results_are_float64_arrays_of_the_joint_shape(robot, rng):
    q, qd, qdd = (x[0] for x in _states(rng, robot.model, 1))
    tau = robot.inverse_dynamics(q, qd, qdd)
    assert tau.shape == (6,) and tau.dtype == np.float64
    M = robot.mass_matrix(q)
    assert M.shape == (6, 6) and M.flags.c_contiguous
    T = robot.inverse_dynamics_batch(np.tile(q, (4, 1)), np.tile(qd, (4, 1)), np.tile(qdd, (4, 1)))
    assert T.shape == (4, 6) and T.flags.c_contiguous and T.dtype == np.float64
    # lists and integer arrays convert, as before
    np.testing.assert_array_equal(robot.gravity(list(q)), robot.gravity(q))
    np.testing.assert_array_equal(robot.gravity(np.zeros(6, dtype=int)), robot.gravity(np.zeros(6)))


@pytest.mark.parametrize(
    "call,message",
    [
        (lambda d, Z: d.inverse_dynamics_batch(Z(3), Z(4), Z(3)), r"^QD: expected shape \(3, 6\), got \(4, 6\)$"),
        (lambda d, Z: d.gravity_batch(np.zeros(6)), r"^Q: expected shape \(N, 6\), got \(6,\)$"),
        (lambda d, Z: d.coriolis_batch(Z(2), np.zeros((2, 5))), r"^QD: expected shape \(2, 6\), got \(2, 5\)$"),
        (lambda d, Z: d.mass_matrix_batch("abc"), r"^Q: expected an array of shape \(N, 6\)$"),
        (
            lambda d, Z: d.nonlinear_effects_batch(Z(3), np.where(np.eye(3, 6) > 0, np.nan, 0)),
            r"^QD: row 0 is not finite$",
        ),
        (lambda d, Z: d.forward_dynamics_batch(Z(2), Z(2), np.full((2, 6), np.inf)), r"^TAU: row 0 is not finite$"),
        (
            lambda d, Z: d.inverse_dynamics(np.zeros((2, 6)), Z(1)[0], Z(1)[0]),
            r"^q: expected shape \(6,\), got \(2, 6\)$",
        ),
        (lambda d, Z: d.set_payload(1.0, [0, 0]), r"^com: expected shape \(3,\), got \(2,\)$"),
        (lambda d, Z: d.set_payload(1.0, [0, 0, 0], np.eye(2)), r"^inertia: expected a 3x3 array, got shape \(2, 2\)$"),
    ],
)
def test_bad_shapes_raise_value_errors_naming_the_argument(robot, call, message):
    with pytest.raises(ValueError, match=message):
        call(robot, lambda N: np.zeros((N, 6)))


@pytest.mark.parametrize("which", ["vp6242", "vp6242_thesis_dh", "planar2"])
def test_batch_forms_equal_the_per_state_calls(which, rng):
    model = getattr(densort, which)()
    d = densort.Dynamics(model)
    Q, QD, QDD = _states(rng, model, 40)
    tau = d.inverse_dynamics_batch(Q, QD, QDD)
    # the batch loops in C++ over the very same calls: equal to the bit
    np.testing.assert_array_equal(tau, [d.inverse_dynamics(*x) for x in zip(Q, QD, QDD)])
    np.testing.assert_array_equal(d.gravity_batch(Q), [d.gravity(q) for q in Q])
    np.testing.assert_array_equal(d.coriolis_batch(Q, QD), [d.coriolis(*x) for x in zip(Q, QD)])
    np.testing.assert_array_equal(d.nonlinear_effects_batch(Q, QD), [d.nonlinear_effects(*x) for x in zip(Q, QD)])
    M = d.mass_matrix_batch(Q)
    np.testing.assert_array_equal(M, [d.mass_matrix(q) for q in Q])
    np.testing.assert_array_equal(
        d.forward_dynamics_batch(Q, QD, tau), [d.forward_dynamics(*x) for x in zip(Q, QD, tau)]
    )
    # and they are the dynamics: tau = M qdd + N (2.1), qdd = M^-1 (tau - N) (2.2)
    N = d.nonlinear_effects_batch(Q, QD)
    scale = max(1.0, np.abs(tau).max())
    assert np.abs(np.einsum("kij,kj->ki", M, QDD) + N - tau).max() <= 1e-10 * scale
    assert np.abs(d.forward_dynamics_batch(Q, QD, tau) - QDD).max() <= 1e-8 * max(1.0, np.abs(QDD).max())
    assert d.inverse_dynamics_batch(Q[:0], QD[:0], QDD[:0]).shape == (0, model.dof)


# ------------------------------------------------------------ tables
def test_a_model_prints_as_a_table_of_its_joints():
    for model in (densort.vp6242(), densort.planar2()):
        text = repr(model)
        lines = text.splitlines()
        assert lines[0].startswith(f"RobotModel '{model.name}': {model.dof} revolute joints, from {model.source}")
        rows = [l for l in lines if re.match(r"^\s*\d+\s", l)]
        assert len(rows) == model.dof
        for j, (row, drive, link) in enumerate(zip(rows, model.drives, model.links)):
            cells = row.split()
            assert cells[0] == str(j + 1) and cells[1] == drive.name
            numbers = [float(x) for x in re.findall(r"-?\d+\.\d+", row.split(")")[-1])]
            q_min, q_max, qd_max, tau_max, mass, gear = numbers
            assert abs(q_min - np.degrees(drive.q_min)) <= 0.05 and abs(q_max - np.degrees(drive.q_max)) <= 0.05
            assert abs(qd_max - np.degrees(drive.qd_max)) <= 0.05 and abs(tau_max - drive.torque_max) <= 0.005
            assert abs(mass - link.mass) <= 5e-5 and abs(gear - drive.gear_ratio) <= 0.05
        assert "flange" in text and "gravity" in text
    assert "Dynamics of RobotModel 'vp6242'" in repr(densort.Dynamics(densort.vp6242()))


def test_the_table_gives_each_joint_frame():
    model = densort.vp6242()
    origins, _ = _core.robot_frames(model)
    rows = [l for l in repr(model).splitlines() if re.match(r"^\s*\d+\s", l)]
    for row, T in zip(rows, origins):
        xyz = [float(x) for x in re.search(r"xyz \(([^)]*)\)", row).group(1).split()]
        np.testing.assert_allclose(xyz, T[:3, 3], atol=5e-5)


def test_gains_print_as_their_constructor_call():
    pid = _core.PidGains(kp=[100, 90, 80, 70, 60, 50.5], kv=np.full(6, 40.0), ki=np.full(6, 1 / 3))
    back = eval(repr(pid), {"PidGains": _core.PidGains})
    for f in ("kp", "kv", "ki"):
        np.testing.assert_array_equal(getattr(back, f), getattr(pid, f))
    vs = _core.VsGains(
        F=np.array([[1.0, 2.0, 0.1]] * 2),
        alpha=[3.0, 4.0],
        beta=[0.5, 0.25],
        dof=2,
        injection="model",
        boundary_layer=1e-3,
    )
    back = eval(repr(vs), {"VsGains": _core.VsGains})
    for f in ("F", "alpha", "beta", "boundary_layer", "injection"):
        np.testing.assert_array_equal(getattr(back, f), getattr(vs, f))
    assert repr(_core.VsGains()).startswith("VsGains(F=[[1.73, 2.05, 0.9], ")


# ------------------------------------------------------------ pickling
def _models():
    vp = densort.vp6242()
    pi = _core.standard_parameters(vp) * np.repeat(np.linspace(0.9, 1.1, 6), _core.JOINT_PARAMETERS)
    return {
        "vp6242": vp,
        "thesis_dh": densort.vp6242_thesis_dh(),
        "planar2": densort.planar2(),
        "scaled": vp.scaled([1.1, 0.9, 1.2, 1.0, 0.8, 1.3]),
        "identified": _core.model_with_parameters(vp, pi),
    }


@pytest.mark.parametrize("name", ["vp6242", "thesis_dh", "planar2", "scaled", "identified"])
def test_a_pickled_model_computes_what_the_original_does(name, rng):
    model = _models()[name]
    back = pickle.loads(pickle.dumps(model))
    assert type(back) is densort.RobotModel
    assert (back.name, back.source, back.dof, back.joint_names) == (
        model.name,
        model.source,
        model.dof,
        model.joint_names,
    )
    assert repr(back) == repr(model)
    a, b = densort.Dynamics(model), densort.Dynamics(back)
    Q, QD, QDD = _states(rng, model, 30)
    np.testing.assert_array_equal(b.inverse_dynamics_batch(Q, QD, QDD), a.inverse_dynamics_batch(Q, QD, QDD))
    np.testing.assert_array_equal(b.mass_matrix_batch(Q), a.mass_matrix_batch(Q))
    np.testing.assert_array_equal(b.forward_kinematics(Q[0]), a.forward_kinematics(Q[0]))
    for f in ("q_min", "q_max", "qd_max", "tau_max", "gravity_vector"):
        np.testing.assert_array_equal(getattr(back, f), getattr(model, f))
    np.testing.assert_array_equal(_core.standard_parameters(back), _core.standard_parameters(model))
    c = copy.deepcopy(model)
    np.testing.assert_array_equal(densort.Dynamics(c).gravity_batch(Q), a.gravity_batch(Q))


def test_a_pickled_workspace_keeps_its_payload(rng):
    d = densort.Dynamics(densort.vp6242())
    d.set_payload(1.5, [0.01, 0.0, 0.05], np.diag([1e-3, 2e-3, 3e-3]))
    back = pickle.loads(pickle.dumps(d))
    assert back.payload.mass == 1.5
    np.testing.assert_array_equal(back.payload.inertia, d.payload.inertia)
    Q, QD, QDD = _states(rng, d.model, 20)
    np.testing.assert_array_equal(back.inverse_dynamics_batch(Q, QD, QDD), d.inverse_dynamics_batch(Q, QD, QDD))
    assert np.abs(back.gravity_batch(Q) - densort.Dynamics(d.model).gravity_batch(Q)).max() > 0.1  # it is there


def test_bodies_and_drives_pickle():
    body = _core.RigidBody(2.0, [0.1, 0, 0], np.diag([0.1, 0.2, 0.25]))
    b = pickle.loads(pickle.dumps(body))
    assert repr(b) == repr(body) and b.mass == 2.0
    for drive in densort.vp6242().drives:
        back = pickle.loads(pickle.dumps(drive))
        assert repr(back) == repr(drive)
        for f in (
            "gear_ratio",
            "torque_constant",
            "rotor_inertia",
            "viscous_friction",
            "coulomb_friction",
            "coulomb_smoothing",
            "q_min",
            "q_max",
            "qd_max",
            "qdd_max",
            "current_max",
            "encoder_counts_per_deg",
        ):
            assert getattr(back, f) == getattr(drive, f)


def test_pickled_gains_give_the_same_control(rng):
    model = densort.vp6242()
    pid = _core.PidGains(kp=np.linspace(50, 100, 6), kv=np.linspace(30, 60, 6), ki=np.full(6, 2.0))
    vs = _core.VsGains(alpha=np.linspace(10, 20, 6), injection="model")
    pid2, vs2 = pickle.loads(pickle.dumps((pid, vs)))
    forced = _core.PidGains(kp=np.full(6, 1.0), kv=np.full(6, 1.0), ki=np.full(6, 5.0), force=True)  # fails (3.21)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(forced)).ki, forced.ki)
    q, qd, qdd = _states(rng, model, 1)
    args = (q[0], qd[0], q[0] + 0.01, qd[0] * 0.9, qdd[0])
    a = _core.Controller(_core.ControllerKind.CTPID_VS, model, pid, vs)
    b = _core.Controller(_core.ControllerKind.CTPID_VS, pickle.loads(pickle.dumps(model)), pid2, vs2)
    for _ in range(3):  # the integral term too
        ra, rb = a.compute(*args), b.compute(*args)
        for k in ra:
            np.testing.assert_array_equal(rb[k], ra[k])
    assert np.abs(ra["Y"]).max() > 0


def test_a_tampered_pickle_is_refused_naming_what():
    model = densort.vp6242()
    state = model.__getstate__()
    state["link"][2] = (-1.0,) + tuple(state["link"][2][1:])
    with pytest.raises(ValueError, match="link 3"):
        densort.RobotModel.__new__(densort.RobotModel).__setstate__(state)
    state = model.__getstate__()
    state["version"] = 99
    with pytest.raises(ValueError, match="pickle version"):
        densort.RobotModel.__new__(densort.RobotModel).__setstate__(state)
    with pytest.raises(ValueError, match="kp"):
        _core.PidGains.__new__(_core.PidGains).__setstate__((np.full(6, np.nan), np.ones(6), np.ones(6)))


# ------------------------------------------------------------ one model type
def test_every_loader_returns_the_model_type():
    for f in (densort.vp6242, densort.vp6242_thesis_dh, densort.vp6242_public_dh, densort.planar2):
        assert type(f()) is densort.RobotModel
    loaded = densort.load_robot(densort.data_path("vp6242.urdf"), densort.data_path("vp6242_drive.yaml"))
    assert type(loaded) is densort.RobotModel and repr(loaded) == repr(densort.vp6242())


def test_the_old_dynamics_on_a_model_still_work_and_are_deprecated(rng):
    model = densort.vp6242()
    q, qd, qdd = (x[0] for x in _states(rng, model, 1))
    with pytest.warns(DeprecationWarning, match="drop '.model'"):
        assert model.model is model
    with pytest.warns(DeprecationWarning, match=r"densort.Dynamics\(model\).inverse_dynamics"):
        tau = model.inverse_dynamics(q, qd, qdd)
    np.testing.assert_array_equal(tau, densort.Dynamics(model).inverse_dynamics(q, qd, qdd))
    with pytest.warns(DeprecationWarning):  # one workspace per model: its payload stays
        model.set_payload(1.0, [0, 0, 0])
    with pytest.warns(DeprecationWarning):
        assert model.payload.mass == 1.0
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        _ = model.nonsense


# ------------------------------------------------------------ enums
def test_states_and_reasons_are_int_enums_of_the_cpp_tables():
    assert issubclass(densort.State, enum.IntEnum) and issubclass(densort.Reason, enum.IntEnum)
    assert {s.value: s.name for s in densort.State} == dict(_core.state_table()) == reasons.STATES
    table = _core.reason_table()
    assert {r.value: r.name for r in densort.Reason} == {c: n.upper() for c, n, _ in table}
    assert {r.value: r.__doc__ for r in densort.Reason} == {c: t for c, _, t in table}
    assert densort.State.FAULT == 4 and densort.State(5).name == "ESTOP"
    assert densort.Reason(27) is densort.Reason.FOLLOWING_ERROR == reasons.CODES["following_error"]
    assert densort.Reason.UNAUTHENTICATED == 14


# ------------------------------------------------------------ stubs
def test_the_package_ships_its_stubs_and_py_typed():
    pkg = Path(densort.__file__).parent
    assert (pkg / "py.typed").is_file()
    shipped = (pkg / "_core.pyi").read_text()
    assert shipped == (REPO / "python/densort/_core.pyi").read_text()
    compile(shipped, "_core.pyi", "exec")
    assert "def inverse_dynamics_batch(" in shipped and "class SupervisorState(enum.IntEnum)" in shipped


@pytest.mark.process
def test_the_committed_stubs_are_the_generated_ones():
    gen = subprocess.run(["bash", str(REPO / "tools/stubs"), "--print"], capture_output=True, text=True, timeout=120)
    assert gen.returncode == 0, gen.stderr
    assert gen.stdout == (REPO / "python/densort/_core.pyi").read_text(), (
        "python/densort/_core.pyi is not what the bindings generate: run tools/stubs and commit it"
    )


_TYPED_USE = """
import numpy as np
from densort import _core
d = _core.Dynamics(_core.load_robot("x.urdf", "x.yaml"))
tau = d.inverse_dynamics(np.zeros(6), [0.0] * 6, np.zeros(6))
T = d.inverse_dynamics_batch(np.zeros((3, 6)), np.zeros((3, 6)), np.zeros((3, 6)))
s: _core.SupervisorState = _core.SupervisorState.FAULT
r: int = _core.Reason.FOLLOWING_ERROR
"""


@pytest.mark.slow
def test_the_stubs_type_check_a_use_and_catch_a_misuse(tmp_path):
    """mypy reads the shipped stubs: a right use checks, a wrong one (a
    missing argument, an enum member that does not exist) is an error."""
    from mypy import api as mypy

    good, bad = tmp_path / "good.py", tmp_path / "bad.py"
    good.write_text(_TYPED_USE)
    bad.write_text(_TYPED_USE + "d.inverse_dynamics(np.zeros(6))\nx = _core.SupervisorState.RUNNING\n")
    args = ["--follow-imports=silent", "--no-incremental", "--python-executable", sys.executable]
    out, err, rc = mypy.run(args + [str(good)])
    assert rc == 0, out + err
    out, _, rc = mypy.run(args + [str(bad)])
    assert rc == 1
    assert 'Missing positional arguments "qd", "qdd"' in out and '"RUNNING"' in out, out


# ------------------------------------------------------------ plots
@pytest.mark.process
def test_plotting_leaves_the_backend_alone(tmp_path):
    """densort.plots draws on Figure objects: the process's backend (here svg,
    set by the 'user' first) is the same after plotting, and pyplot is never
    imported (so a notebook's inline backend is untouched)."""
    code = f"""
import sys, matplotlib
matplotlib.use("svg")
import numpy as np
from densort.viz import plots
N = 50
st = {{"utime": np.arange(N, dtype=np.int64) * 1000, "cycle": np.arange(N), "njoints": np.full(N, 2),
      "q_ref": np.zeros((N, 2)), "q": np.ones((N, 2)), "e": np.ones((N, 2)), "tau_cmd": np.zeros((N, 2))}}
paths = plots.plot_status(st, {str(tmp_path)!r})
assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
assert "matplotlib.pyplot" not in sys.modules
print(len(paths), all(p.stat().st_size > 1000 for p in paths))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["3", "True"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["timing.png", "torques.png", "tracking.png"]
