"""The convex MPC quadratic program (Di Carlo et al. 2018, section IV), solved by OSQP.

Sparse (non-condensed) form: the decision vector stacks the predicted states and the forces,

    z = (x[1], ..., x[N], u[0], ..., u[N-1]),

with the single-rigid-body dynamics as equality constraints and, per foot and step, the
linearised friction pyramid (paper eq. 22-23) and the normal-force bound ``0 <= f_z <= f_max c``
(``c`` = 1 in stance, 0 in swing, which also zeroes f_x and f_y through the pyramid).
The matrices are set up once; a solve writes only the yaw- and foot-dependent values into
OSQP's constraint data, the new bounds and the linear cost term, and warm-starts from the
previous solution shifted by one step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from arrl.controllers.mpc.srb import GRAVITY, N_FORCE, N_STATE, SingleRigidBody

N_LEGS = 4
ROWS_PER_FOOT = 5  # four pyramid faces and the normal-force bound
USABLE = ("solved", "solved inaccurate", "maximum iterations reached")


@dataclass(frozen=True)
class MPCConfig:
    """Options of the convex MPC problem."""

    horizon: int = 10  # N, prediction steps (Di Carlo: 10)
    mu: float = 0.4  # friction coefficient of the pyramid (Di Carlo et al. 2018)
    f_max: float = 120.0  # N, upper bound of a stance foot's normal force (Di Carlo et al. 2018)
    # Diagonal of Q for (roll, pitch, yaw, x, y, z, wx, wy, wz, vx, vy, vz). Cheetah-Software's Mini
    # Cheetah weights (0.25, 0.25, 10, 2, 2, 50, 0, 0, 0.3, 0.2, 0.2, 0.1) let this model drift off a
    # stand (unstable even on its own model over a 10-step horizon); roll, pitch, x, y and the rates
    # raised until standing holds still and trotting stays level.
    state_weights: tuple[float, ...] = (20.0, 20.0, 10.0, 20.0, 20.0, 50.0, 1.0, 1.0, 0.3, 1.0, 1.0, 0.1)
    # alpha, weight of |f - f_ref|^2 with f_ref the stance feet's equal share of the weight
    # (Cheetah-Software's value; about f_ref, not 0, so the plan does not sag at the horizon's end)
    force_weight: float = 4e-5
    eps_abs: float = 1e-4  # OSQP absolute tolerance
    eps_rel: float = 1e-4  # OSQP relative tolerance
    max_iter: int = 4000  # OSQP iteration cap; a capped solution is still used (it is feasible-ish)
    adaptive_rho_interval: int = 25  # OSQP iterations between step-size updates (fixed: deterministic)

    def __post_init__(self):
        if self.horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {self.horizon}")
        if not self.mu > 0 or not self.f_max > 0:
            raise ValueError("mu and f_max must be positive")
        if len(self.state_weights) != N_STATE or min(self.state_weights) < 0:
            raise ValueError(f"state_weights needs {N_STATE} non-negative values")
        if not self.force_weight > 0:
            raise ValueError("force_weight must be positive")
        if self.max_iter < 1 or self.adaptive_rho_interval < 1:
            raise ValueError("max_iter and adaptive_rho_interval must be >= 1")


@dataclass
class Solution:
    forces: np.ndarray  # (4, 3) world-frame ground reaction forces of the first step
    states: np.ndarray  # (N, 12) predicted states
    status: str
    iterations: int
    osqp_time: float  # s, OSQP's own run time (update of the factorisation + solve)


class _Pattern:
    """COO triplets collected block by block, compiled once into CSC with a map to its data."""

    def __init__(self):
        self.rows, self.cols, self.values = [], [], []
        self.size = 0

    def add(self, rows, cols, values) -> slice:
        rows, cols = np.broadcast_arrays(np.asarray(rows), np.asarray(cols))
        values = np.broadcast_to(np.asarray(values, float), rows.shape)
        self.rows.append(rows.ravel())
        self.cols.append(cols.ravel())
        self.values.append(values.ravel())
        start, self.size = self.size, self.size + rows.size
        return slice(start, self.size)

    def compile(self, shape) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
        """The CSC matrix, the COO values, and the permutation COO -> CSC data order."""
        rows, cols = np.concatenate(self.rows), np.concatenate(self.cols)
        tags = np.arange(1, self.size + 1, dtype=float)  # nonzero tags keep every slot
        matrix = sp.coo_matrix((tags, (rows, cols)), shape=shape).tocsc()
        if matrix.nnz != self.size:
            raise AssertionError("duplicate entries in the QP pattern")
        order = matrix.data.astype(int) - 1
        values = np.concatenate(self.values)
        matrix.data = values[order]
        return matrix, values, order


class ConvexMPC:
    """The MPC problem of one robot; call :meth:`solve` once per MPC period."""

    def __init__(self, body: SingleRigidBody, dt: float, config: MPCConfig = MPCConfig()):
        self.body, self.dt, self.config = body, dt, config
        n = config.horizon
        self.n_x, self.n_u = n * N_STATE, n * N_FORCE
        self._n_eq = n * N_STATE
        n_rows = self._n_eq + n * N_LEGS * ROWS_PER_FOOT
        weights = np.tile(np.asarray(config.state_weights, float), n)
        self._q_weights = weights
        cost = sp.diags(np.concatenate([2 * weights, np.full(self.n_u, 2 * config.force_weight)])).tocsc()

        pattern, self._slots = self._constraint_pattern()
        matrix, self._values, self._order = pattern.compile((n_rows, self.n_x + self.n_u))
        self._lower = np.zeros(n_rows)
        self._upper = np.zeros(n_rows)
        self._friction_bounds(np.ones((n, N_LEGS), bool))
        self._solver = osqp.OSQP()
        self._solver.setup(
            cost, np.zeros(self.n_x + self.n_u), matrix, self._lower, self._upper,
            verbose=False, warm_starting=True, polishing=False, eps_abs=config.eps_abs,
            eps_rel=config.eps_rel, max_iter=config.max_iter,
            # a fixed rho-adaptation interval: OSQP's automatic one is set from measured setup time,
            # which would make the iterates (and the robot) depend on the machine's load
            adaptive_rho_interval=config.adaptive_rho_interval,
        )
        self._previous: tuple[np.ndarray, np.ndarray] | None = None
        self._forces = np.zeros((N_LEGS, 3))

    # --- set-up ----------------------------------------------------------------------
    def _x_col(self, k: int) -> int:
        """First column of x[k], k = 1..N."""
        return (k - 1) * N_STATE

    def _u_col(self, k: int, leg: int) -> int:
        return self.n_x + k * N_FORCE + 3 * leg

    def _constraint_pattern(self):
        n, dt, mu = self.config.horizon, self.dt, self.config.mu
        p = _Pattern()
        eye3 = np.arange(3)
        block_r, block_c = np.meshgrid(eye3, eye3, indexing="ij")  # row-major 3x3 slots
        slots = {}
        # x[k+1] - A_k x[k] - B_k u[k] = c  (row block k; x[0] is data, it goes to the bounds)
        for k in range(n):
            rows = k * N_STATE + np.arange(N_STATE)
            p.add(rows, self._x_col(k + 1) + np.arange(N_STATE), 1.0)
            if k > 0:
                p.add(rows, self._x_col(k) + np.arange(N_STATE), -1.0)
                p.add(k * N_STATE + 3 + eye3, self._x_col(k) + 9 + eye3, -dt)  # p <- v
            for leg in range(N_LEGS):
                u = self._u_col(k, leg)
                p.add(k * N_STATE + 9 + eye3, u + eye3, -dt / self.body.mass)  # v <- f / m
                p.add(k * N_STATE + 3 + eye3, u + eye3, -0.5 * dt * dt / self.body.mass)  # p <- f / m
        # the blocks that change with yaw and footholds, contiguous in (k, leg, row, col) order
        slots["theta_omega"] = p.add(
            [(k * N_STATE + block_r) for k in range(1, n)], [(self._x_col(k) + 6 + block_c) for k in range(1, n)], 1.0
        ) if n > 1 else slice(0, 0)
        slots["omega_force"] = p.add(
            [[k * N_STATE + 6 + block_r for _ in range(N_LEGS)] for k in range(n)],
            [[self._u_col(k, leg) + block_c for leg in range(N_LEGS)] for k in range(n)], 1.0,
        )
        slots["theta_force"] = p.add(
            [[k * N_STATE + block_r for _ in range(N_LEGS)] for k in range(n)],
            [[self._u_col(k, leg) + block_c for leg in range(N_LEGS)] for k in range(n)], 1.0,
        )
        # friction pyramid and normal bound, per step and foot (constant coefficients)
        for k in range(n):
            for leg in range(N_LEGS):
                row, u = self._n_eq + (k * N_LEGS + leg) * ROWS_PER_FOOT, self._u_col(k, leg)
                for face, (axis, sign) in enumerate([(0, -1), (0, 1), (1, -1), (1, 1)]):
                    p.add([row + face, row + face], [u + axis, u + 2], [1.0, sign * mu])
                p.add(row + 4, u + 2, 1.0)
        return p, slots

    def _friction_bounds(self, contact: np.ndarray) -> None:
        rows = self._n_eq + np.arange(contact.size * ROWS_PER_FOOT).reshape(-1, ROWS_PER_FOOT)
        lower = np.array([-np.inf, 0.0, -np.inf, 0.0, 0.0])
        upper = np.array([0.0, np.inf, 0.0, np.inf, 0.0])
        self._lower[rows] = lower
        self._upper[rows] = upper
        self._upper[rows[:, 4]] = self.config.f_max * contact.ravel()

    # --- one solve ----------------------------------------------------------------------
    def solve(self, x0: np.ndarray, x_ref: np.ndarray, yaw: np.ndarray, feet_rel: np.ndarray,
              contact: np.ndarray) -> Solution:
        """Forces for the first step.

        Args:
            x0: measured state (12,).
            x_ref: reference states x[1..N] (N, 12).
            yaw: yaw about which step k is linearised (N,), usually the reference's.
            feet_rel: feet relative to the CoM at each step (N, 4, 3), world axes.
            contact: stance flags (N, 4) from the gait.
        """
        dyn = self.body.discretise(yaw, feet_rel, self.dt)
        v, s = self._values, self._slots
        v[s["theta_omega"]] = -dyn.theta_omega[1:].ravel()
        v[s["omega_force"]] = -dyn.omega_force.ravel()
        v[s["theta_force"]] = -dyn.theta_force.ravel()

        affine = np.tile(dyn.gravity, self.config.horizon)
        first = x0.copy()  # A_0 x0
        first[0:3] += dyn.theta_omega[0] @ x0[6:9]
        first[3:6] += dyn.pos_vel * x0[9:12]
        affine[:N_STATE] += first
        self._lower[: self._n_eq] = affine
        self._upper[: self._n_eq] = affine
        self._friction_bounds(contact)
        linear = np.zeros(self.n_x + self.n_u)
        linear[: self.n_x] = -2 * self._q_weights * x_ref.ravel()
        share = self.body.mass * GRAVITY / np.maximum(contact.sum(axis=1, keepdims=True), 1)
        linear[self.n_x + 2:: 3] = -2 * self.config.force_weight * (share * contact).ravel()

        self._solver.update(q=linear, l=self._lower, u=self._upper, Ax=v[self._order])
        if self._previous is not None:
            self._solver.warm_start(x=self._previous[0], y=self._previous[1])
        result = self._solver.solve(raise_error=False)
        status = result.info.status
        if status in USABLE and np.all(np.isfinite(result.x)):
            self._forces = result.x[self.n_x: self.n_x + N_FORCE].reshape(N_LEGS, 3).copy()
            self._previous = self._shifted(result.x, result.y)
            states = result.x[: self.n_x].reshape(-1, N_STATE).copy()
        else:  # keep the last forces; restart cold next time
            self._previous = None
            states = np.tile(x0, (self.config.horizon, 1))
        return Solution(self._forces.copy(), states, status, int(result.info.iter), float(result.info.run_time))

    def _shifted(self, x: np.ndarray, y: np.ndarray):
        """Warm start for the next period: the plan moved one step on, last step repeated."""
        n = self.config.horizon
        xs = x[: self.n_x].reshape(n, N_STATE)
        us = x[self.n_x:].reshape(n, N_FORCE)
        x_next = np.concatenate([xs[1:], xs[-1:], us[1:], us[-1:]], axis=None)
        y_eq = y[: self._n_eq].reshape(n, N_STATE)
        y_fr = y[self._n_eq:].reshape(n, -1)
        y_next = np.concatenate([y_eq[1:], y_eq[-1:], y_fr[1:], y_fr[-1:]], axis=None)
        return x_next, y_next
