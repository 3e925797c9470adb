"""One step of every world and agent, as one value: what a learner stores (``learner.observe(step)``) and a
replay memory records (``memory.add(step)``).

The same fields travel in two layouts. A learner takes the env's, E worlds (S * E for a run group) by N
agents: views (E, N, C, h, w), features (E, N, F), actions and rewards (E, N), the flags (E,), global maps
(E, Cg, H, W). A memory takes its own, M memories by S streams (:meth:`AgentLayout.to_memory
<pursuit_marl.learners.base.AgentLayout.to_memory>` moves a step from the first to the second): views
(M, S, C, h, w), actions and rewards (M, S), flags and global maps per group (G, S, ...).
"""

from __future__ import annotations

from typing import NamedTuple

import torch

__all__ = ["Transition"]


class Transition(NamedTuple):
    """One env step of every world and agent (see the module docstring for the two layouts)."""

    view: torch.Tensor
    """The view the actions were taken in; read only on a memory's first step (and after ``break_streams``):
    later it is the previous step's next view, already stored."""
    features: torch.Tensor
    """The features the actions were taken in (read as ``view`` is)."""
    actions: torch.Tensor
    """The actions taken (integers in 0..A-1)."""
    rewards: torch.Tensor
    """The rewards the step gave (the env's; the learner chooses what it learns from, ``learned_rewards``)."""
    terminated: torch.Tensor
    """Whether the step ended each world's episode by its rules (bool): no bootstrapping past it."""
    truncated: torch.Tensor
    """Whether the step ended each world's episode at the step limit (bool): bootstrapping goes on."""
    next_view: torch.Tensor
    """The view after the step, after auto-reset (the env's ``res.obs``)."""
    next_features: torch.Tensor
    """The features after the step, after auto-reset."""
    final_view: torch.Tensor | None = None
    """The finished episode's last view before auto-reset (``res.info.final_obs``; equal to ``next_view``
    where no episode ended); None only where no episode ended at this step."""
    final_features: torch.Tensor | None = None
    """The finished episode's last features (as ``final_view``)."""
    global_map: torch.Tensor | None = None
    """``env.global_map()`` before the step: given exactly when the learner uses the global map."""
    next_global_map: torch.Tensor | None = None
    """``env.global_map()`` after the step (after auto-reset)."""
    final_global_map: torch.Tensor | None = None
    """The finished episode's last global map before auto-reset (``res.info.final_global_map``, with
    ``env.record_final_map``); passing the map after the step instead makes a truncated transition bootstrap
    from the new episode's first map."""
