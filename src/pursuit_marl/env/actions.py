"""The actions a step is given: checked, and joined into one array of the world's own kind.

``step`` takes both teams' integer actions as tensors, arrays or nested lists; a
wrong shape, dtype or value is a one-line ``ValueError`` naming the team, raised
before anything moves.
"""

from __future__ import annotations

import numpy as np
import torch

from .arrays import host_array
from .config import NUM_PREDATOR_ACTIONS, NUM_PREY_ACTIONS


def checked_actions(predator_actions, prey_actions, shape: tuple[int, int, int], kernels, device, counts, xp):
    """Both teams' actions as one new (E, N+M) int64 array of ``xp`` (predators first), checked.

    shape: (E, N, M); counts: (N+M,) the actions each agent has (17 for a predator, 9 for a prey).
    """
    E, N, M = shape
    predator_actions = _action_tensor(predator_actions, (E, N), "predator_actions")
    try:
        prey_actions = _action_tensor(prey_actions, (E, M), "prey_actions")
    except ValueError:
        _check_range(predator_actions, NUM_PREDATOR_ACTIONS, "predator_actions")
        raise
    if kernels.arrays == "numpy":
        actions = np.concatenate([host_array(predator_actions), host_array(prey_actions)], 1)
    else:
        actions = torch.cat([predator_actions.to(device), prey_actions.to(device)], 1)
    if kernels.sync_free:
        # checked on the device without waiting for it: a bad action stops at the next synchronisation
        bad = (actions < 0) | (actions >= counts)
        torch._assert_async(~bad.any(), "PursuitEnv.step: an action is out of range (predators 0..16, prey 0..8)")
    elif xp.out_of_range(actions, counts):
        _check_range(predator_actions, NUM_PREDATOR_ACTIONS, "predator_actions")
        _check_range(prey_actions, NUM_PREY_ACTIONS, "prey_actions")
    return actions


def _action_tensor(actions, shape, name: str) -> torch.Tensor:
    if type(actions) is torch.Tensor and actions.dtype == torch.int64 and actions.shape == shape:
        return actions  # the usual case, checked quickly
    if not isinstance(actions, torch.Tensor):
        actions = torch.as_tensor(np.asarray(actions))
    if tuple(actions.shape) != shape:
        raise ValueError(f"{name} must have shape {shape} (worlds, agents), got {tuple(actions.shape)}")
    if actions.dtype.is_floating_point or actions.dtype.is_complex or actions.dtype == torch.bool:
        raise ValueError(f"{name} must be an integer tensor, got {actions.dtype}")
    return actions.to(torch.int64)


def _check_range(actions: torch.Tensor, n_actions: int, name: str) -> None:
    a = actions.cpu()
    if bool(((a < 0) | (a >= n_actions)).any()):
        raise ValueError(f"{name} must lie in 0..{n_actions - 1}, got values {int(a.min())}..{int(a.max())}")
