"""Grasp MPC (paper eqs. 13-19): raise the grip force while re-allocating it for balance.

    min  J_guide + J_wrench + J_vel + J_acc (+ reference: J_tan_mismatch + J_joint_load)
    s.t. f_n,next = f_n,meas + (K_s,h J(q_d) u)_n    (all 3 axes if tangential_model: hard)
         sum_i f_n,i,next = F_des                    (soft by an exact L1 slack)
         f_i,next in the friction cone of mu_hat     (exact SOC, or an inscribed pyramid)
         u_arm = 0, step bounds

The guide keeps fingers that do not touch yet on the path; joints of touching
chains lose their guide weight and get a heavier velocity weight. The same
program with `independent=True` is the independent-forces baseline: every
contact tracks its own target, no wrench, cone or force-sum terms.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from coorgrasp_drake.approach_mpc import common_motion_terms
from coorgrasp_drake.config import GraspConfig, SolverConfig
from coorgrasp_drake.conic_qp import ConicQp, friction_pyramid_rows
from coorgrasp_drake.cost_terms import QuadraticCostBuilder, Residual
from coorgrasp_drake.drake_program import ProgramCache
from coorgrasp_drake.exceptions import InvalidInput
from coorgrasp_drake.mpc_tick import MpcSolution, MpcTick, VariableLayout, solve_mpc

_REGULARIZATION = 1e-10


@dataclass(frozen=True, eq=False)
class _Skeleton:
    """The constant arrays of one grasp-program structure (built once, copied per tick)."""

    layout: VariableLayout
    model_rows: np.ndarray  # force components tied by the motion-contact equality
    tangential: np.ndarray  # tangential force components (soft model rows)
    A_eq: np.ndarray  # f-part identity and the force-sum row; u-part filled per tick
    A_in: np.ndarray  # friction pyramid rows (u-part of increase-force rows per tick)
    lb_in: np.ndarray
    ub_in: np.ndarray
    x_lb: np.ndarray  # force and slack bounds; u-part filled per tick
    x_ub: np.ndarray
    cone_starts: tuple[int, ...]


@functools.lru_cache(maxsize=128)
def _skeleton(n: int, m: int, num_slack: int, hard_model: bool, force_sum: bool,
              cones: str, faces: int, mu: float, increase_force: bool) -> _Skeleton:
    layout = VariableLayout(n, m, num_slack)
    model = np.arange(3 * m) if hard_model else 3 * np.arange(m)
    tangential = np.setdiff1d(np.arange(3 * m), 3 * np.arange(m))
    A_eq = np.zeros((len(model) + force_sum, layout.num_vars))
    A_eq[np.arange(len(model)), n + model] = 1.0
    if force_sum:
        A_eq[-1, layout.f_normal] = 1.0
        A_eq[-1, layout.slack] = [-1.0, 1.0][:num_slack]
    starts = tuple(range(n, n + 3 * m, 3)) if cones != "none" else ()
    A_in = np.zeros((0, layout.num_vars))
    if cones == "pyramid":
        A_in = friction_pyramid_rows(layout.num_vars, starts, mu, faces)
    lb_in, ub_in = np.full(len(A_in), -np.inf), np.zeros(len(A_in))
    if increase_force and m:
        A_in = np.vstack([A_in, np.zeros((m, layout.num_vars))])
        lb_in, ub_in = np.r_[lb_in, np.zeros(m)], np.r_[ub_in, np.full(m, np.inf)]
    x_lb, x_ub = layout.bounds(np.zeros(n), np.zeros(n))
    for array in (A_eq, A_in, lb_in, ub_in, x_lb, x_ub):
        array.setflags(write=False)
    return _Skeleton(layout, model, tangential, A_eq, A_in, lb_in, ub_in, x_lb, x_ub,
                     starts if cones == "soc" else ())


def grasp_qp(tick: MpcTick, config: GraspConfig, num_arm: int, slack_weight: float, *,
             friction_cone: str = "soc", pyramid_faces: int = 4, independent: bool = False,
             independent_weight: float = 1.0, joint_names: Sequence[str] = ()
             ) -> tuple[ConicQp, VariableLayout, QuadraticCostBuilder]:
    """The grasp program of this tick as arrays (no Drake)."""
    n, m = tick.n, tick.m
    if m and not independent and tick.G is None:
        raise InvalidInput("the grasp MPC needs the grasp matrix G in its tick")
    force_sum = m > 0 and not independent
    hard_model = independent or config.tangential_model == "hard"
    cones = "none" if (independent or not m) else friction_cone
    sk = _skeleton(n, m, 2 if (force_sum and slack_weight > 0) else 0, hard_model, force_sum,
                   cones, pyramid_faces, config.friction_mu, config.increase_force and not
                   independent)
    layout = sk.layout
    hand = slice(num_arm, n)
    in_contact = np.zeros(n, bool) if tick.in_contact is None else tick.in_contact
    guide_w = np.where(in_contact[hand], 0.0, config.guide_weight)
    velocity_w = np.where(in_contact, config.velocity_weight
                          * config.contact_joint_velocity_factor, config.velocity_weight)
    cost = QuadraticCostBuilder(layout.num_vars)
    for term in common_motion_terms(tick, layout, hand, guide_w, velocity_w,
                                    config.acceleration_weight):
        cost.add(term)
    u, f = layout.u, layout.f
    KJ = tick.KJ
    if m:
        if config.tangential_motion_weight:
            cost.add(Residual.make("tangential_motion", u, tick.J_qd, np.zeros(3 * m),
                                   np.tile([0.0, 1.0, 1.0], m) * config.tangential_motion_weight))
        if independent:
            cost.add(Residual.make("force_tracking", f, None, tick.f_target,
                                   independent_weight))
        else:
            cost.add(Residual.make("wrench", f, tick.G, np.zeros(6), config.wrench_weight))
            normal_J = tick.J_qd[0::3, hand]  # (m, n_h): normal rows, hand columns
            cost.add(Residual.make("joint_load", layout.f_normal, normal_J.T,
                                   np.zeros(n - num_arm), config.joint_load_weight))
        if not hard_model:  # soft tangential model: penalize the mismatch of f_t
            t = sk.tangential
            A_t = np.zeros((len(t), layout.f.stop))
            A_t[:, u] = -KJ[t]
            A_t[np.arange(len(t)), n + t] = 1.0
            cost.add(Residual.make("tangential_mismatch", slice(0, layout.f.stop), A_t,
                                   tick.f_meas[t], config.tangential_mismatch_weight))
        cost.add_ridge(f, _REGULARIZATION)
    cost.c[layout.slack] += slack_weight

    rows = sk.model_rows
    A_eq = sk.A_eq.copy()
    A_eq[: len(rows), u] = -KJ[rows]
    b_eq = tick.f_meas[rows]
    if force_sum:
        b_eq = np.append(b_eq, tick.force_target)
    A_in = sk.A_in
    if config.increase_force and m and not independent:
        A_in = A_in.copy()
        A_in[-m:, u] = KJ[0::3]  # predicted normal-force change >= 0
    x_lb, x_ub = sk.x_lb.copy(), sk.x_ub.copy()
    x_lb[u], x_ub[u] = tick.u_lower, tick.u_upper
    x_lb[:num_arm] = x_ub[:num_arm] = 0.0  # the arm is frozen while grasping
    qp = ConicQp(
        H=cost.H, c=cost.c, A_eq=A_eq, b_eq=b_eq, A_in=A_in, lb_in=sk.lb_in, ub_in=sk.ub_in,
        x_lb=x_lb, x_ub=x_ub, cone_starts=sk.cone_starts,
        mu=config.friction_mu if sk.cone_starts else 0.0,
        var_names=layout.names(joint_names) if joint_names else (), constant=cost.constant,
    )
    return qp, layout, cost


class GraspMpc:
    """The grasp program, built once per contact count and updated every tick."""

    def __init__(self, config: GraspConfig, solver: SolverConfig, num_arm: int,
                 joint_names: Sequence[str] = (), *, independent: bool = False,
                 independent_weight: float = 1.0):
        self.config = config
        self.num_arm = num_arm
        self.solver_config = solver
        self.joint_names = tuple(joint_names)
        self.independent = independent
        self.independent_weight = independent_weight
        self.programs = ProgramCache(solver.name, solver.log_file)

    def solve(self, tick: MpcTick) -> MpcSolution:
        s = self.solver_config
        return solve_mpc(
            lambda slack: grasp_qp(
                tick, self.config, self.num_arm, slack, friction_cone=s.friction_cone,
                pyramid_faces=s.pyramid_faces, independent=self.independent,
                independent_weight=self.independent_weight, joint_names=self.joint_names),
            self.programs, tick.f_meas, s.force_sum_slack_weight)
