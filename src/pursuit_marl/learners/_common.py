"""Plumbing every ensemble learner (DQN, DRQN, A2C) shares.

- :func:`init_learner`: the constructor's argument checks and common attributes;
- :class:`AgentLayout`: env tensors (E, N, ...) to the ensemble's (n_nets, rows, ...) and back;
- the flat, safetensors-ready state of networks and Adam (``online.*``, ``optim.*``), and of a
  whole replay-based Q learner (:func:`q_learner_state_dict` / :func:`load_q_learner_state_dict`);
- :func:`gradient_step` (every update's backward, clipping and Adam step), :func:`sync_target`
  and :func:`q_update_step` (a Q learner's gradient step with its periodic target sync);
- :func:`learner_metadata`: the JSON description saved beside a checkpoint;
- :func:`adam_impl`: which Adam kernel to use on a device.
"""

from __future__ import annotations

from typing import Any, Sequence

import torch
from torch import nn

from ..errors import ConfigError
from ._config import _is_int
from .ensemble import clip_grad_norm_per_member_

__all__ = ["init_learner", "AgentLayout", "network_tensors", "load_network_tensors", "optimizer_tensors",
           "load_optimizer_tensors", "q_learner_state_dict", "load_q_learner_state_dict", "adam_impl", "ADAM_STATE",
           "gradient_step", "sync_target", "q_update_step", "learner_metadata"]

ADAM_STATE = ("step", "exp_avg", "exp_avg_sq", "max_exp_avg_sq")


def init_learner(learner: Any, config: Any, config_cls: type, *, num_agents: int, num_envs: int,
                 view_shape: Sequence[int], feature_size: int, num_actions: int,
                 global_shape: Sequence[int] | None, device: Any, seed: int, max_actions: int | None = None) -> None:
    """Check a learner's constructor arguments and set the attributes every learner has.

    Sets ``config``, ``num_agents``, ``num_envs``, ``num_actions``, ``view_shape``, ``feature_size``,
    ``global_shape``, ``device``, ``seed``, ``centralised``, ``n_nets`` (1 centralised, N
    distributed) and ``rows`` (network rows per world step: E distributed, E * N centralised).
    ``max_actions``: the largest action count the learner's storage can hold (replay: 256).
    Bad arguments raise ``ConfigError("<Learner>.<arg>=<value> is invalid: ...")``.
    """
    name = type(learner).__name__
    if not isinstance(config, config_cls):
        article = "an" if config_cls.__name__[0] in "AEIOU" else "a"
        raise TypeError(f"config must be {article} {config_cls.__name__}, got {type(config).__name__}")
    for arg, v, lo in (("num_agents", num_agents, 1), ("num_envs", num_envs, 1), ("num_actions", num_actions, 2)):
        if not _is_int(v) or v < lo:
            raise ConfigError(f"{name}.{arg}={v!r} is invalid: allowed is an integer >= {lo}.")
    if max_actions is not None and num_actions > max_actions:
        raise ConfigError(f"{name}.num_actions={num_actions} is invalid: replay stores actions as uint8, "
                          f"allowed is <= {max_actions}.")
    if config.global_state != (global_shape is not None):
        raise ConfigError(
            f"{name}.global_shape={global_shape!r} is invalid with {config_cls.__name__}.global_state="
            f"{config.global_state}: pass the env.state() shape (Cg, H, W) exactly when global_state is True."
        )
    learner.config = config
    learner.num_agents, learner.num_envs, learner.num_actions = num_agents, num_envs, num_actions
    learner.view_shape = tuple(int(v) for v in view_shape)
    learner.feature_size = int(feature_size)
    learner.global_shape = None if global_shape is None else tuple(int(v) for v in global_shape)
    learner.device = torch.device(device)
    learner.seed = seed
    learner.centralised = config.mode == "centralised"
    learner.n_nets = 1 if learner.centralised else num_agents
    learner.rows = num_envs * num_agents if learner.centralised else num_envs


# ---------------------------------------------------------------------- env <-> network layout
class AgentLayout:
    """Moves env tensors (E, N, ...) to the ensemble layout and back.

    Distributed: (n_nets = N, rows = E, ...); centralised: (1, rows = E * N, ...), world-major.
    Memory streams: E (distributed) or E * N (centralised).
    """

    def __init__(self, num_agents: int, centralised: bool, view_shape: Sequence[int], feature_size: int,
                 global_shape: Sequence[int] | None, device: torch.device) -> None:
        self.num_agents, self.centralised, self.device = num_agents, centralised, device
        self.view_shape, self.feature_size = tuple(view_shape), feature_size
        self.global_shape = None if global_shape is None else tuple(global_shape)

    def to_nets(self, x: torch.Tensor) -> torch.Tensor:
        x = x.to(self.device)
        if self.centralised:
            return x.reshape(1, x.shape[0] * x.shape[1], *x.shape[2:])
        return x.transpose(0, 1)

    def from_nets(self, y: torch.Tensor, e: int) -> torch.Tensor:
        if self.centralised:
            return y.reshape(e, self.num_agents, *y.shape[2:])
        return y.transpose(0, 1)

    def world_rows(self, x_E: torch.Tensor) -> torch.Tensor:
        """A per-world tensor (E, ...) as per-row (rows, ...) of the network layout."""
        x_E = x_E.to(self.device)
        return x_E.repeat_interleave(self.num_agents, dim=0) if self.centralised else x_E

    def global_to_nets(self, g: torch.Tensor | None, e: int) -> torch.Tensor | None:
        if self.global_shape is None:
            if g is not None:
                raise ValueError("global_state given but the learner was built without global_state=True")
            return None
        if g is None or tuple(g.shape) != (e, *self.global_shape):
            raise ValueError(f"global_state must be (E={e}, {self.global_shape}), got {None if g is None else tuple(g.shape)}")
        g = g.to(self.device)
        if self.centralised:
            return g.unsqueeze(1).expand(e, self.num_agents, *g.shape[1:]).reshape(1, e * self.num_agents, *g.shape[1:])
        return g.unsqueeze(0).expand(self.num_agents, *g.shape)

    def global_to_memory(self, g: torch.Tensor | None) -> torch.Tensor | None:
        if g is None or self.global_shape is None:
            return g
        return self.world_rows(g)

    def check_obs(self, view: torch.Tensor, feat: torch.Tensor) -> int:
        e = view.shape[0]
        if tuple(view.shape) != (e, self.num_agents, *self.view_shape) or tuple(feat.shape) != (e, self.num_agents, self.feature_size):
            raise ValueError(
                f"expected view (E, N={self.num_agents}, {self.view_shape}) and features (E, N, {self.feature_size}), "
                f"got {tuple(view.shape)} and {tuple(feat.shape)}"
            )
        return e


def network_tensors(prefix: str, net: nn.Module) -> dict[str, torch.Tensor]:
    return {f"{prefix}.{k}": v.detach().clone() for k, v in net.state_dict().items()}


def load_network_tensors(prefix: str, net: nn.Module, state: dict[str, torch.Tensor]) -> None:
    own = net.state_dict()
    sub = {k[len(prefix) + 1:]: v for k, v in state.items() if k.startswith(prefix + ".")}
    if set(sub) != set(own):
        raise ValueError(f"{prefix} parameters do not match: missing {sorted(set(own) - set(sub))}, "
                         f"unexpected {sorted(set(sub) - set(own))}")
    for k, v in sub.items():
        if tuple(v.shape) != tuple(own[k].shape):
            raise ValueError(f"{prefix}.{k} has shape {tuple(v.shape)}, expected {tuple(own[k].shape)}")
    net.load_state_dict(sub)


def optimizer_tensors(net: nn.Module, optimizer: torch.optim.Optimizer) -> dict[str, torch.Tensor]:
    """Adam moments as ``optim.<param name>.<step|exp_avg|exp_avg_sq>`` (present after a first step)."""
    out = {}
    state = optimizer.state_dict()["state"]
    for i, (name, _) in enumerate(net.named_parameters()):
        for k, v in state.get(i, {}).items():
            out[f"optim.{name}.{k}"] = v.detach().clone() if torch.is_tensor(v) else torch.tensor(v)
    return out


def load_optimizer_tensors(net: nn.Module, optimizer: torch.optim.Optimizer, state: dict[str, torch.Tensor]) -> None:
    sd = optimizer.state_dict()
    opt_state: dict[int, dict[str, torch.Tensor]] = {}
    for i, (name, _) in enumerate(net.named_parameters()):
        entry = {k: state[f"optim.{name}.{k}"] for k in ADAM_STATE if f"optim.{name}.{k}" in state}
        if entry:
            opt_state[i] = entry
    sd["state"] = opt_state
    optimizer.load_state_dict(sd)


def adam_impl(device: torch.device) -> dict[str, bool]:
    """The fused Adam kernel on CPU and CUDA (the fastest measured), foreach elsewhere."""
    return {"fused": True} if device.type in ("cpu", "cuda") else {"foreach": True}


def q_learner_state_dict(learner: Any, include_replay: bool = False) -> dict[str, torch.Tensor]:
    """A replay-based Q learner's state (DQN, DRQN) as a flat dict of plain tensors.

    Keys: ``online.*``, ``target.*`` (network parameters), ``optim.<param>.<step|exp_avg|exp_avg_sq>``,
    ``counters.num_updates``, ``generator.act``, ``replay.generator.<m>``, and with
    ``include_replay`` the whole memory under ``replay.*`` (large: see ``memory.nbytes``).
    """
    out = {**network_tensors("online", learner.online), **network_tensors("target", learner.target),
           **optimizer_tensors(learner.online, learner.optimizer)}
    out["counters.num_updates"] = torch.tensor(learner.num_updates, dtype=torch.int64)
    out["generator.act"] = learner.act_generator.get_state()
    for k, v in learner.memory.state_dict().items():
        if include_replay or k.startswith("generator."):
            out[f"replay.{k}"] = v.clone()
    return out


def load_q_learner_state_dict(learner: Any, state: dict[str, torch.Tensor]) -> None:
    """Restore what :func:`q_learner_state_dict` returned (same config and shapes)."""
    load_network_tensors("online", learner.online, state)
    load_network_tensors("target", learner.target, state)
    load_optimizer_tensors(learner.online, learner.optimizer, state)
    learner.num_updates = int(state["counters.num_updates"])
    learner.act_generator.set_state(state["generator.act"])
    replay = {k[len("replay."):]: v for k, v in state.items() if k.startswith("replay.")}
    if "view_bits" in replay:
        learner.memory.load_state_dict(replay)
    else:
        for m, g in enumerate(learner.memory.generators):
            g.set_state(replay[f"generator.{m}"])


def gradient_step(learner: Any, per_network_loss: torch.Tensor) -> dict[str, torch.Tensor]:
    """One optimizer step of every network from its own loss (``per_network_loss``, (n_nets,)).

    The losses are summed before backward, so that each network gets exactly its own loss's
    gradient; with ``config.grad_clip`` each member's gradient is clipped on its own. Counts the
    update in ``learner.num_updates``. Returns ``{"grad_norm": (n_nets,)}`` (before clipping)
    when clipping, else ``{}``.
    """
    learner.optimizer.zero_grad(set_to_none=True)
    per_network_loss.sum().backward()
    out = {}
    if learner.config.grad_clip is not None:
        out["grad_norm"] = clip_grad_norm_per_member_(learner.params, learner.n_nets, learner.config.grad_clip)
    learner.optimizer.step()
    learner.num_updates += 1
    return out


@torch.no_grad()
def sync_target(learner: Any) -> None:
    """Copy the online networks into the target networks."""
    for t, o in zip(learner.target.parameters(), learner.online.parameters()):
        t.copy_(o)


def q_update_step(learner: Any, per_network_loss: torch.Tensor) -> dict[str, torch.Tensor]:
    """:func:`gradient_step`, then the target sync every ``config.target_update`` updates (DQN, DRQN)."""
    out = gradient_step(learner, per_network_loss)
    if learner.num_updates % learner.config.target_update == 0:
        learner.sync_target()
    return out


def learner_metadata(learner: Any) -> dict[str, Any]:
    """JSON-able description of a learner to save beside its state dict (config, shapes, counters)."""
    return {
        "config": learner.config.to_dict(), "algorithm": learner.config.algorithm,
        "num_agents": learner.num_agents, "num_envs": learner.num_envs, "view_shape": list(learner.view_shape),
        "feature_size": learner.feature_size, "num_actions": learner.num_actions,
        "global_shape": None if learner.global_shape is None else list(learner.global_shape),
        "seed": learner.seed, "num_updates": learner.num_updates, "n_nets": learner.n_nets,
    }
