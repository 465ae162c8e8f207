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

from collections.abc import Sequence

import numpy as np

from coorgrasp_drake.approach_mpc import common_motion_terms, model_rows
from coorgrasp_drake.config import GraspConfig, SolverConfig
from coorgrasp_drake.conic_qp import ConicQp, friction_pyramid_rows
from coorgrasp_drake.cost_terms import QuadraticCostBuilder, Residual
from coorgrasp_drake.drake_program import ProgramCache
from coorgrasp_drake.exceptions import InvalidInput
from coorgrasp_drake.mpc_tick import MpcSolution, MpcTick, VariableLayout, solve_mpc

_REGULARIZATION = 1e-10


def grasp_qp(tick: MpcTick, config: GraspConfig, num_arm: int, slack_weight: float, *,
             friction_cone: str = "soc", pyramid_faces: int = 4, independent: bool = False,
             independent_weight: float = 1.0, joint_names: Sequence[str] = ()
             ) -> tuple[ConicQp, VariableLayout, QuadraticCostBuilder]:
    """The grasp program of this tick as arrays (no Drake)."""
    n, m = tick.n, tick.m
    if m and not independent and tick.G is None:
        raise InvalidInput("the grasp MPC needs the grasp matrix G in its tick")
    force_sum = m > 0 and not independent
    layout = VariableLayout(n, m, 2 if (force_sum and slack_weight > 0) else 0)
    hand = np.arange(num_arm, n)
    in_contact = (np.zeros(n, bool) if tick.in_contact is None else np.asarray(tick.in_contact))
    guide_w = np.where(in_contact[hand], 0.0, config.guide_weight)
    velocity_w = np.full(n, config.velocity_weight)
    velocity_w[in_contact] *= config.contact_joint_velocity_factor
    cost = QuadraticCostBuilder(layout.num_vars)
    for term in common_motion_terms(tick, layout, hand, guide_w, velocity_w,
                                    config.acceleration_weight):
        cost.add(term)
    u, f = np.arange(n), np.arange(layout.f.start, layout.f.stop)
    tangential = np.sort(np.concatenate([3 * np.arange(m) + 1, 3 * np.arange(m) + 2]))
    hard_model = independent or config.tangential_model == "hard"
    if m:
        if config.tangential_motion_weight:
            cost.add(Residual.make("tangential_motion", u, tick.J_qd, np.zeros(3 * m),
                                   np.tile([0.0, 1.0, 1.0], m) * config.tangential_motion_weight))
        if independent:
            cost.add(Residual.make("force_tracking", f, np.eye(3 * m), tick.f_target,
                                   independent_weight))
        else:
            cost.add(Residual.make("wrench", f, tick.G, np.zeros(6), config.wrench_weight))
            normal_J = tick.J_qd[0::3][:, hand]  # (m, n_h): normal rows, hand columns
            cost.add(Residual.make("joint_load", layout.f_index(0), normal_J.T,
                                   np.zeros(len(hand)), config.joint_load_weight))
        if not hard_model:
            A_model, b_model = model_rows(tick, layout, tangential)
            cols = np.arange(layout.f.stop)
            cost.add(Residual.make("tangential_mismatch", cols, A_model[:, cols], b_model,
                                   config.tangential_mismatch_weight))
        cost.H[layout.f, layout.f] += _REGULARIZATION * np.eye(3 * m)
    cost.c[layout.slack] += slack_weight

    rows = np.arange(3 * m) if hard_model else 3 * np.arange(m)
    A_eq, b_eq = model_rows(tick, layout, rows)
    if force_sum:
        row = np.zeros((1, layout.num_vars))
        row[0, layout.f_index(0)] = 1.0
        if layout.num_slack:
            row[0, layout.slack] = [-1.0, 1.0]
        A_eq = np.vstack([A_eq, row])
        b_eq = np.append(b_eq, tick.force_target)

    cone_starts: tuple[int, ...] = ()
    A_in = np.zeros((0, layout.num_vars))
    if m and not independent:
        starts = tuple(int(k) for k in layout.f_index(0))
        if friction_cone == "soc":
            cone_starts = starts
        else:
            A_in = friction_pyramid_rows(layout.num_vars, starts, config.friction_mu,
                                         pyramid_faces)
    lb_in, ub_in = np.full(len(A_in), -np.inf), np.zeros(len(A_in))
    if m and config.increase_force and not independent:
        KJ_n = np.zeros((m, layout.num_vars))
        KJ_n[:, layout.u] = (tick.K_s @ tick.J_qd)[0::3]
        A_in = np.vstack([A_in, KJ_n])
        lb_in = np.append(lb_in, np.zeros(m))
        ub_in = np.append(ub_in, np.full(m, np.inf))

    x_lb, x_ub = layout.bounds(tick.u_lower, tick.u_upper)
    x_lb[:num_arm] = x_ub[:num_arm] = 0.0  # the arm is frozen while grasping
    qp = ConicQp(
        H=cost.H, c=cost.c, A_eq=A_eq, b_eq=b_eq, A_in=A_in, lb_in=lb_in, ub_in=ub_in,
        x_lb=x_lb, x_ub=x_ub, cone_starts=cone_starts,
        mu=config.friction_mu if cone_starts else 0.0,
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
