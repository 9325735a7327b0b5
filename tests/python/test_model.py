"""The bound robot model: worked example, identities, an independent numpy RNE,
bad input. The C++ tests cross-check against KDL; these cross-check the binding
and the numbers against a second implementation written here."""

import numpy as np
import pytest

import densort


def test_worked_example_inverse_dynamics():
    tau = densort.Dynamics(densort.planar2()).inverse_dynamics([np.pi / 2, 0], [1, 2], [3, 4])
    np.testing.assert_allclose(tau, [0.777865, 0.197365], atol=1e-6)


@pytest.mark.parametrize("q2", [-2.0, 0.0, 0.5, 1.5, 3.0])
def test_worked_example_mass_matrix_eq_2_14(q2):
    M = densort.Dynamics(densort.planar2()).mass_matrix([0.3, q2])
    c = np.cos(q2)
    np.testing.assert_allclose(
        M, [[0.134695 + 0.063 * c, 0.014695 + 0.0315 * c], [0.014695 + 0.0315 * c, 0.014695]], atol=1e-12
    )


def _random_states(model, rng, n):
    q = rng.uniform(model.q_min, model.q_max, size=(n, model.dof))
    qd = rng.uniform(-3, 3, size=(n, model.dof))
    qdd = rng.uniform(-10, 10, size=(n, model.dof))
    return q, qd, qdd


@pytest.mark.parametrize("factory", [densort.vp6242, densort.vp6242_thesis_dh])
def test_identities_on_1000_random_states(factory, rng):
    d = densort.Dynamics(factory())
    for q, qd, qdd in zip(*_random_states(d.model, rng, 1000)):
        tau = d.inverse_dynamics(q, qd, qdd)
        M = d.mass_matrix(q)
        rhs = M @ qdd + d.inverse_dynamics(q, qd, np.zeros(d.dof))
        assert np.linalg.norm(tau - rhs) <= 1e-10 * max(1.0, np.linalg.norm(tau))
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0
        qdd2 = d.forward_dynamics(q, qd, tau)
        assert np.linalg.norm(qdd2 - qdd) <= 1e-9 * max(1.0, np.linalg.norm(qdd))


# ---------------------------------------------------------------- an independent RNE
def _rot(axis, a):
    """Rotation about a unit axis (Rodrigues)."""
    axis = np.asarray(axis, float)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def _numpy_rne_urdf(q, qd, qdd, g=9.81):
    """Newton-Euler in the WORLD frame, straight from the tables of docs/model.md (not
    from densort's files): a second implementation of a different form."""
    origins = [(0, 0, 0.155), (0, 0, 0.125), (0, 0, 0.210), (-0.075, 0, 0), (0, 0, 0.210), (0, 0, 0.070)]
    axes = [(0, 0, 1), (0, 1, 0), (0, 1, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1)]
    spec = [
        (3.0, (0, 0, 0.070), 0.060, 0.125),
        (2.5, (0, 0, 0.105), 0.045, 0.210),
        (1.8, (-0.040, 0, 0.030), 0.045, 0.100),
        (1.2, (0, 0, 0.120), 0.035, 0.210),
        (0.6, (0, 0, 0.030), 0.030, 0.070),
        (0.1, (0, 0, 0.010), 0.020, 0.020),
    ]
    n = 6
    R = np.eye(3)
    p = np.zeros(3)
    w = np.zeros(3)
    wd = np.zeros(3)
    a = np.array([0, 0, g])  # base acceleration = -gravity
    zs, ps, F, Nm, cs = [], [], [], [], []
    for i in range(n):
        p = p + R @ np.array(origins[i])  # joint origin, world
        z = R @ np.array(axes[i])  # joint axis, world
        R = R @ _rot(axes[i], q[i])
        m, c_loc, r, h = spec[i]
        c = p + R @ np.array(c_loc)  # COM, world
        ixx = m * (3 * r * r + h * h) / 12
        Ic = R @ np.diag([ixx, ixx, m * r * r / 2]) @ R.T
        w_new = w + qd[i] * z
        wd_new = wd + qdd[i] * z + np.cross(w, qd[i] * z)
        # acceleration of the joint origin p (a is the acceleration of the previous origin)
        prev = ps[-1] if ps else np.zeros(3)
        a_p = a + np.cross(wd, p - prev) + np.cross(w, np.cross(w, p - prev))
        ac = a_p + np.cross(wd_new, c - p) + np.cross(w_new, np.cross(w_new, c - p))
        F.append(m * ac)
        Nm.append(Ic @ wd_new + np.cross(w_new, Ic @ w_new))
        zs.append(z)
        ps.append(p)
        cs.append(c)
        w, wd, a = w_new, wd_new, a_p
    tau = np.zeros(n)
    f = np.zeros(3)
    nn = np.zeros(3)  # wrench on link i+1 at its joint origin
    for i in reversed(range(n)):
        f_next, n_next = f, nn
        f = F[i] + f_next
        nn = Nm[i] + np.cross(cs[i] - ps[i], F[i]) + n_next + (np.cross(ps[i + 1] - ps[i], f_next) if i + 1 < n else 0)
        tau[i] = nn @ zs[i]
    return tau


@pytest.mark.slow
def test_against_independent_numpy_rne(robot, rng):
    m = robot.model
    jm = np.array(
        [
            d.reflected_inertia if hasattr(d, "reflected_inertia") else d.rotor_inertia * d.gear_ratio**2
            for d in m.drives
        ]
    )
    for q, qd, qdd in zip(*_random_states(m, rng, 200)):
        ref = _numpy_rne_urdf(q, qd, qdd)
        tau = robot.inverse_dynamics(q, qd, qdd) - jm * qdd - robot.friction(qd)
        np.testing.assert_allclose(tau, ref, atol=1e-9, rtol=0)
        g_ref = _numpy_rne_urdf(q, np.zeros(6), np.zeros(6))
        np.testing.assert_allclose(robot.gravity(q), g_ref, atol=1e-9, rtol=0)
        # M column j = rne(q, 0, e_j) without gravity
        M_ref = np.column_stack([_numpy_rne_urdf(q, np.zeros(6), np.eye(6)[j], g=0.0) for j in range(6)])
        np.testing.assert_allclose(robot.mass_matrix(q) - np.diag(jm), M_ref, atol=1e-9, rtol=0)


def test_urdf_and_public_dh_agree_on_flange_position(robot, rng):
    dh = densort.Dynamics(densort.vp6242_public_dh())
    sign = np.array([1, -1, -1, 1, -1, 1])
    C = dh.forward_kinematics(np.zeros(6))[:3, :3].T @ robot.forward_kinematics(np.zeros(6))[:3, :3]
    for q in rng.uniform(-np.pi, np.pi, size=(1000, 6)):
        Tu, Td = robot.forward_kinematics(q), dh.forward_kinematics(q * sign)
        assert np.linalg.norm(Tu[:3, 3] - Td[:3, 3]) <= 1e-12
        assert np.abs(Tu[:3, :3] - Td[:3, :3] @ C).max() <= 1e-12


def test_payload_changes_gravity_and_can_be_removed(robot):
    q = np.radians([0, 90, 0, 0, 0, 0])
    d = densort.Dynamics(densort.vp6242())
    g0 = d.gravity(q)
    d.set_payload(1.0, [0, 0, 0])
    assert abs(abs(d.gravity(q)[1] - g0[1]) - 9.81 * 0.49) < 1e-9
    d.set_payload(0.0, [0, 0, 0])
    np.testing.assert_allclose(d.gravity(q), g0, atol=1e-12)


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "method,args,name",
    [
        ("inverse_dynamics", (np.zeros(5), np.zeros(6), np.zeros(6)), "q"),
        ("inverse_dynamics", (np.zeros(6), np.full(6, np.nan), np.zeros(6)), "qd"),
        ("inverse_dynamics", (np.zeros(6), np.zeros(6), [0, 0, 0, np.inf, 0, 0]), "qdd"),
        ("mass_matrix", (np.zeros((6, 1)),), "q"),
        ("forward_dynamics", (np.zeros(6), np.zeros(6), [1, 2, 3]), "tau"),
        ("gravity", ("abc",), "q"),
    ],
)
def test_bad_arrays_raise_value_error_naming_the_argument(robot, method, args, name):
    with pytest.raises(ValueError, match=rf"^{name}(\[|:)"):
        getattr(robot, method)(*args)


def test_bad_files_name_the_file_and_field(tmp_path):
    with pytest.raises(ValueError, match="nope.urdf: cannot open"):
        densort.load_robot(tmp_path / "nope.urdf", densort.data_path("vp6242_drive.yaml"))
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nlinks:\n  - {a: 1, d: 0, alpha: 0, mass: -1, com: [0,0,0], inertia: [1,1,1,0,0,0]}\n")
    with pytest.raises(ValueError, match=r"bad.yaml:\d+: field 'links\[0\].mass': mass must be >= 0"):
        densort.load_robot(bad)
    with pytest.raises(ValueError, match="unknown tip link 'tool0'"):
        densort.load_robot(densort.data_path("vp6242.urdf"), densort.data_path("vp6242_drive.yaml"), tip_link="tool0")
