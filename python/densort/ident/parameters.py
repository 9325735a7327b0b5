"""The identification's constants and errors, the standard parameters of a model and its base parameters
(Gautier's numerical method: QR with column pivoting of the regressor stacked over random states). (docs/identification.md)"""

from __future__ import annotations

import dataclasses
import hashlib
from typing import List

import numpy as np

from densort import _core
from densort.errors import ConfigError

DEG = np.pi / 180.0
NP = 13  # standard parameters per joint
LINK_NAMES = ("m", "hx", "hy", "hz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
CUTOFF_HZ = 20.0  # zero-phase low-pass of q and tau (4th-order Butterworth, both directions)
FILTER_ORDER = 4
DECIMATE = 10  # 1 kHz -> 100 Hz after the filter (decimate=None: to about 100 Hz from any rate)
COULOMB_SMOOTHING = 0.02  # rad/s: the tanh scale of the identified Coulomb law (the plant's law, docs/model.md)
COULOMB_CUTOFF_HZ = 200.0  # the wide-band velocity the Coulomb column is computed from (process())
MAX_CONDITION = 1e4  # a base regressor worse than this is "too little excitation"


class IdentError(ConfigError):
    """Bad input to identification: the message names the cause."""


# ---------------------------------------------------------------- parameters
def standard_parameters(robot, payload=None) -> np.ndarray:
    """The 13 n standard parameters of a model (payload merged into the last link)."""
    return _core.standard_parameters(robot, payload)


def parameter_names(n: int) -> List[str]:
    return [f"{b}_{i + 1}" for i in range(n) for b in LINK_NAMES + ("Ia", "fv", "fc")]


def robot_fingerprint(robot) -> str:
    """A hash of what the regressor depends on: joint frames, flange and gravity."""
    origins, flange = _core.robot_frames(robot)
    blob = np.concatenate([np.ravel(o) for o in origins] + [np.ravel(flange), robot.gravity_vector])
    return hashlib.sha256(np.round(blob, 9).tobytes()).hexdigest()[:16]


@dataclasses.dataclass
class BaseParameters:
    """beta = K pi: the identifiable combinations of the standard parameters.

    ``independent`` are the standard parameters kept as columns (Y_b = Y[:, independent]);
    row k of K says what beta_k is made of (``names``)."""

    K: np.ndarray
    independent: np.ndarray
    rank: int
    names: List[str]
    diag_R: np.ndarray

    def of(self, pi) -> np.ndarray:
        return self.K @ np.asarray(pi, float)

    def columns(self, Y) -> np.ndarray:
        return np.asarray(Y)[..., self.independent]


def _random_states(robot, samples: int, rng: np.random.Generator):
    n = robot.dof
    q = rng.uniform(-np.pi, np.pi, (samples, n))
    qd = rng.uniform(-1, 1, (samples, n)) * np.minimum(robot.qd_max, 5.0)
    qdd = rng.uniform(-20, 20, (samples, n))
    return q, qd, qdd


def base_parameters(
    robot, samples: int = 2000, seed: int = 0, tol: float = 1e-8, coulomb_smoothing: float = COULOMB_SMOOTHING
) -> BaseParameters:
    """Gautier's numerical base parameters: W = Y stacked over random states,
    W P = Q R (QR with column pivoting), rank r = #{k: |R_kk| > tol |R_00|};
    beta = pi_1 + R1^-1 R2 pi_2, i.e. K = [1, R1^-1 R2] P^T (Gautier 1990;
    Khalil & Dombre 2002, §12.3). Entries of K below 1e-10 are rounded to 0."""
    from scipy.linalg import qr

    rng = np.random.default_rng(seed)
    reg = _core.Regressor(robot, coulomb_smoothing)
    q, qd, qdd = _random_states(robot, samples, rng)
    W = reg.matrix_batch(q, qd, qdd).reshape(-1, reg.parameters)
    _, R, P = qr(W, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    r = int(np.sum(d > tol * d[0]))
    R1, R2 = R[:r, :r], R[:r, r:]
    K = np.zeros((r, reg.parameters))
    K[:, P[:r]] = np.eye(r)
    K[:, P[r:]] = np.linalg.solve(R1, R2)
    K[np.abs(K) < 1e-10] = 0.0
    order = np.argsort(P[:r])  # present the base parameters in the standard order of their leading column
    K, indep = K[order], P[:r][order]
    names = []
    std = parameter_names(robot.dof)
    for k in range(r):
        terms = [std[indep[k]]]
        for j in np.flatnonzero(K[k]):
            if j != indep[k]:
                terms.append(f"{K[k, j]:+.4g} {std[j]}")
        names.append(" ".join(terms))
    return BaseParameters(K=K, independent=indep, rank=r, names=names, diag_R=d)
