"""A TD3 policy whose actor starts at the all-zero action: under :class:`~impedance_gym.policies.ResidualWrapper`,
the scripted baseline at the middle of the gain bounds.

Residual RL starts from a working controller only if the first policy outputs
no correction (Johannink et al. 2019). SB3's randomly initialised actor
outputs actions of about ±0.5 from the first step, which fail PegInHole's
insertion before anything is learned. Here the last linear layer of the actor
(and of its target) starts at zero; its gradients are not zero, so it learns
from there. A separate module so that ``import impedance_gym.policies`` does
not import torch; YAML names it as ``impedance_gym.policies.residual_td3.ZeroResidualTD3Policy``.
"""

from __future__ import annotations

from typing import Any

import torch
from stable_baselines3.td3.policies import TD3Policy


class ZeroResidualTD3Policy(TD3Policy):
    """TD3's ``MlpPolicy`` with the actor's last linear layer (weights and bias) zero at the start."""

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        last = [module for module in self.actor.mu if isinstance(module, torch.nn.Linear)][-1]
        torch.nn.init.zeros_(last.weight)
        torch.nn.init.zeros_(last.bias)
        self.actor_target.load_state_dict(self.actor.state_dict())
