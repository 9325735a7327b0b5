"""densort.Kinematics against Pinocchio (built from the same URDF): forward
kinematics of every frame, the LOCAL_WORLD_ALIGNED Jacobian and J̇q̇ to 1e-12;
the inverse kinematics' Python API; bad input raising ConfigError
(docs/kinematics.md)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import densort
from densort.errors import ConfigError

URDF = str(densort.data_path("vp6242.urdf"))


def _tool() -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = pin.utils.rpyToMatrix(0.1, -0.4, 0.7)
    T[:3, 3] = [0.01, -0.02, 0.12]
    return T


@pytest.fixture(scope="module")
def pinocchio_model():
    """The URDF's model in Pinocchio, with a frame 'tool' fixed to the flange."""
    model = pin.buildModelFromUrdf(URDF)
    flange = model.getFrameId("flange")
    model.addFrame(
        pin.Frame(
            "tool",
            model.frames[flange].parentJoint,
            flange,
            model.frames[flange].placement * pin.SE3(_tool()),
            pin.FrameType.OP_FRAME,
        )
    )
    return model


def _random_q(n: int, rng: np.random.Generator, robot) -> np.ndarray:
    return rng.uniform(robot.q_min, robot.q_max, size=(n, 6))


def test_fk_of_every_frame_and_the_tool_equals_pinocchio(pinocchio_model):
    robot = densort.vp6242()
    kin = densort.Kinematics(robot, tool=_tool())
    data = pinocchio_model.createData()
    for q in _random_q(200, np.random.default_rng(1), robot):
        pin.framesForwardKinematics(pinocchio_model, data, q)
        for name in ("link1", "link3", "link5", "link6", "flange", "tool"):
            M = data.oMf[pinocchio_model.getFrameId(name)]
            T = kin.fk(q, frame=None if name == "tool" else name)
            np.testing.assert_allclose(T, M.homogeneous, rtol=0, atol=1e-12, err_msg=name)


def test_jacobian_and_jdot_qdot_equal_pinocchio(pinocchio_model):
    robot = densort.vp6242()
    kin = densort.Kinematics(robot, tool=_tool())
    data = pinocchio_model.createData()
    tool = pinocchio_model.getFrameId("tool")
    rng = np.random.default_rng(2)
    Q = _random_q(200, rng, robot)
    for q in Q:
        qd = rng.uniform(-2, 2, 6)
        J = pin.computeFrameJacobian(pinocchio_model, data, q, tool, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(kin.jacobian(q), J, rtol=0, atol=1e-12)
        pin.forwardKinematics(pinocchio_model, data, q, qd, np.zeros(6))
        pin.updateFramePlacements(pinocchio_model, data)
        a = pin.getFrameClassicalAcceleration(pinocchio_model, data, tool, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(kin.jdot_qdot(q, qd), a.vector, rtol=0, atol=1e-12)
    np.testing.assert_allclose(kin.jacobian_batch(Q)[7], kin.jacobian(Q[7]), rtol=0, atol=0)
    np.testing.assert_allclose(kin.fk_batch(Q)[3], kin.fk(Q[3]), rtol=0, atol=0)
    assert kin.manipulability(Q[0]) == pytest.approx(abs(np.linalg.det(kin.jacobian(Q[0]))), abs=1e-15)


def test_ik_round_trips_every_solution_and_labels_its_branch():
    robot = densort.vp6242()
    kin = densort.Kinematics(robot, tool=_tool())
    assert kin.has_closed_form
    Q = _random_q(300, np.random.default_rng(3), robot)
    T = kin.fk_batch(Q)
    for q, t in zip(Q, T):
        r = kin.ik(t, q)
        assert r.ok and r.reason == "ok" and r.status == densort._core.IkStatus.OK
        np.testing.assert_allclose(r.q, q, atol=1e-8)
        assert r.position_error <= 1e-10 and r.rotation_error <= 1e-10
        assert r.branch in ("front-up-noflip", "front-up-flip", "back-down-noflip", "back-down-flip")
        sols = kin.ik_all(t)
        assert 1 <= len(sols) <= 8
        for s in sols:
            np.testing.assert_allclose(kin.fk(s.q), t, atol=1e-10)
            assert np.all(s.q >= robot.q_min - 1e-12) and np.all(s.q <= robot.q_max + 1e-12)
        num = kin.ik(t, np.clip(q + 0.3, robot.q_min, robot.q_max), solver="numerical")
        assert num.ok, num.reason
        np.testing.assert_allclose(kin.fk(num.q), t, atol=1e-10)
    batch = kin.ik_batch(T, Q)
    assert batch["ok"].all() and batch["q"].shape == (300, 6)
    np.testing.assert_allclose(batch["q"], Q, atol=1e-8)


def test_ik_failures_say_why():
    robot = densort.vp6242()
    kin = densort.Kinematics(robot)
    seed = np.full(6, 0.5)
    far = np.eye(4)
    far[:3, 3] = [2.0, 0.0, 0.5]
    r = kin.ik(far, seed)
    assert not r.ok and r.status == densort._core.IkStatus.UNREACHABLE
    assert r.reason.startswith("unreachable: 1.5") and r.reason.endswith("m out of reach")
    assert kin.ik_all(far) == []
    batch = kin.ik_batch(np.stack([far, kin.fk(seed)]), seed)
    assert batch["ok"].tolist() == [False, True] and np.isnan(batch["q"][0]).all()
    q = np.array([0.0, 0.0, 0.35, 0.0, 0.7, 0.0])  # the wrist centre 1.5 mm from axis 1
    d = kin.singularity_distances(q)
    assert set(d) == {"wrist", "elbow", "shoulder"} and d["wrist"] == pytest.approx(0.7)
    assert 0.001 < d["shoulder"] < 0.002
    # every solution shares the wrist centre, so every one is as close to the shoulder singularity
    r = kin.ik(kin.fk(q), q, min_distance={"shoulder": 0.01})
    assert r.status == densort._core.IkStatus.SINGULAR and r.singularity == "shoulder"
    assert "too close to the shoulder singularity" in r.reason


def test_bad_input_raises_config_error():
    robot = densort.vp6242()
    kin = densort.Kinematics(robot)
    q = np.full(6, 0.5)
    T = kin.fk(q)
    cases = {
        "q: expected shape (6,)": lambda: kin.fk(np.zeros(5)),
        "q[2] is not finite": lambda: kin.jacobian(np.array([0, 0, np.nan, 0, 0, 0])),
        "T: expected a (4, 4)": lambda: kin.ik(np.eye(3), q),
        "T: not a rigid transform": lambda: kin.ik(T @ np.diag([1, 1, 1.001, 1]), q),
        "T: the last row": lambda: kin.ik(T + np.r_[np.zeros((3, 4)), [[0, 0, 0.5, 0]]], q),
        "is not finite": lambda: kin.ik(np.full((4, 4), np.nan), q),
        "tool: not a rigid transform": lambda: densort.Kinematics(robot, tool=np.diag([1.0, 1, -1, 1])),
        "unknown frame 'wrist'": lambda: kin.fk(q, frame="wrist"),
        "solver: expected": lambda: kin.ik(T, q, solver="magic"),
        "min_distance: unknown key": lambda: kin.ik(T, q, min_distance={"knee": 1.0}),
        "expected shape (N, 4, 4)": lambda: kin.ik_batch(np.eye(4), q),
        "needs 6 joints": lambda: densort.Kinematics(densort.planar2()).ik_all(np.eye(4)),
    }
    for message, call in cases.items():
        with pytest.raises(ConfigError, match=re.escape(message)):
            call()
    assert issubclass(ConfigError, ValueError)


def test_other_arms_use_the_numerical_solver():
    planar = densort.Kinematics(densort.planar2())
    assert not planar.has_closed_form
    q = np.array([0.4, -0.9])
    r = planar.ik(planar.fk(q), np.zeros(2))
    assert r.ok and r.branch is None
    np.testing.assert_allclose(planar.fk(r.q), planar.fk(q), atol=1e-10)


def test_the_docs_python_blocks_run():
    """docs/kinematics.md's Python blocks, in order, in one namespace."""
    page = (Path(__file__).resolve().parents[2] / "docs" / "kinematics.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", page, re.S)
    assert len(blocks) == 2
    namespace: dict = {}
    for b in blocks:
        exec(compile(b, "docs/kinematics.md", "exec"), namespace)
    assert namespace["r"].ok
