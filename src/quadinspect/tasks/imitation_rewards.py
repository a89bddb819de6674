"""Table I of the imitation task: the reward weights and the five reward terms (paper Sec. III.B).

Each term is a pure function of batched torch tensors (``[N, ...]``), so it runs unchanged on a GPU
backend; :class:`~quadinspect.tasks.imitation.ImitationEnv` weighs them with :class:`RewardWeights`.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from quadinspect.tasks import quat as Q


@dataclass(kw_only=True)
class RewardWeights:
    """Table I weights (paper Sec. III.B)."""

    root_pose: float = 0.15
    root_vel: float = 0.1
    end_effector: float = 0.1
    joint_pos: float = 0.6
    joint_vel: float = 0.05


def reward_root_pose(p_ref: torch.Tensor, p: torch.Tensor, q_ref: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """r^p = exp(−20‖p* − p‖² − 10θ²), θ = angle(R* R⁻¹)."""
    theta = Q.quat_angle(Q.quat_mul(q_ref, Q.quat_conj(q)))
    return torch.exp(-20.0 * (p_ref - p).square().sum(-1) - 10.0 * theta.square())


def reward_root_vel(v_ref: torch.Tensor, v: torch.Tensor, w_ref: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """r^v = exp(−2‖v* − v‖² − 0.2‖ω* − ω‖²)."""
    return torch.exp(-2.0 * (v_ref - v).square().sum(-1) - 0.2 * (w_ref - w).square().sum(-1))


def reward_end_effector(x_ref: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """r^e = exp(−40 Σ_e ‖x*_e − x_e‖²), toes relative to the root ``[N, 4, 3]``."""
    return torch.exp(-40.0 * (x_ref - x).square().sum((-1, -2)))


def reward_joint_pos(q_ref: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """r^jp = exp(−5 Σ_j (q*_j − q_j)²)."""
    return torch.exp(-5.0 * (q_ref - q).square().sum(-1))


def reward_joint_vel(qd_ref: torch.Tensor, qd: torch.Tensor) -> torch.Tensor:
    """r^jv = exp(−0.1 Σ_j (q̇*_j − q̇_j)²)."""
    return torch.exp(-0.1 * (qd_ref - qd).square().sum(-1))
