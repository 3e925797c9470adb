"""A2C: synchronous advantage actor-critic, one per agent (distributed) or one shared (centralised).

Network (:class:`ActorCriticNetwork`, an ensemble of ``n_nets`` members): the mlp/conv
torso of the DQN family, then a policy head (Linear -> A logits) and a value head
(Linear -> 1) on the same torso output. ``mode`` as in the DQN family:
``"distributed"`` gives every agent its own network, Adam and gradient clipping (one
batched computation, n_nets = N); ``"centralised"`` shares one network by all agents
(n_nets = 1 over all agents' rows; the agent index is in the features).

No replay: the learner keeps a rollout of the last ``n_steps`` env steps of all E
worlds (:meth:`A2CLearner.observe` once per step; :meth:`A2CLearner.ready` is True when
the rollout is full); :meth:`A2CLearner.update` computes advantages, takes one gradient
step on the whole rollout and clears it.

Advantages (per agent and world, over the rollout's T steps, s'_t the step's next
observation: the episode's final observation where it ended, the env's ``final_obs``):

    gae_lambda = lam:  delta_t = r_t + gamma (1 - term_t) V(s'_t) - V(s_t)
                       A_t = delta_t + gamma lam (1 - done_t) A_{t+1},  A_T = 0,  G_t = A_t + V(s_t)
    gae_lambda None:   G_t = r_t + gamma (1 - term_t) V(s'_t)   where done_t or t = T - 1
                       G_t = r_t + gamma G_{t+1}                otherwise;  A_t = G_t - V(s_t)

with done = terminated | truncated: terminated stops bootstrapping, truncated
bootstraps from the final observation, and neither lets an advantage or return flow
across the boundary (after auto-reset the next step belongs to a new episode). A
rollout cut by :meth:`A2CLearner.break_streams` (worlds reset outside the step loop)
is treated as truncated at its last step. :func:`gae_advantages` and
:func:`nstep_returns` are the vectorised formulas.

Loss per agent, means over the rollout's steps and worlds:

    L = -mean(A_t log pi(a_t | s_t)) + value_coef * mean((G_t - V(s_t))^2) - entropy_coef * mean(H(pi(. | s_t)))

(A_t and G_t carry no gradient), summed over agents for one backward pass, then
per-agent gradient clipping (``grad_clip``) and one Adam step.

Acting: :meth:`A2CLearner.act` samples a ~ pi(. | s) wherever the given epsilon is > 0
(its value is otherwise ignored: no epsilon mixing, which would make the data
off-policy) and takes the most probable action wherever it is exactly 0 (the training
loop passes 0.0 for frozen teams and evaluation). So an epsilon schedule that reaches 0
during training would make training greedy: keep its floor above 0.

Shapes: E worlds, N agents, T rollout steps, A actions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import torch
from torch import nn

from ..checks import is_int, is_number
from .base import EnsembleLearner
from .config import LearnerConfig, validate_learner_fields
from .ensemble import EnsembleLinear
from .networks import build_torso
from .precision import forward_precision
from .transition import Transition

__all__ = ["A2CConfig", "A2CLearner", "ActorCriticNetwork", "advantages_and_returns", "gae_advantages", "nstep_returns"]



# ---------------------------------------------------------------------- returns and advantages
def _check_time_major(rewards: torch.Tensor, *others: torch.Tensor) -> None:
    for o in others:
        if o.shape != rewards.shape:
            raise ValueError(f"all inputs must have the shape of rewards {tuple(rewards.shape)}, got {tuple(o.shape)}")
    if rewards.dim() < 1 or rewards.shape[0] < 1:
        raise ValueError("inputs must be time-major (T, ...) with T >= 1")


def gae_advantages(rewards: torch.Tensor, values: torch.Tensor, next_values: torch.Tensor, terminated: torch.Tensor,
                   truncated: torch.Tensor, gamma: float, lam: float) -> torch.Tensor:
    """Generalised advantage estimates (T, ...) for a time-major rollout (T, ...).

    ``values[t]`` = V(s_t), ``next_values[t]`` = V(s'_t) (the step's next observation; the
    episode's final one where it ended); terminated/truncated as the env's flags of step t.
    ``delta_t = r_t + gamma (1 - term_t) V(s'_t) - V(s_t)``,
    ``A_t = delta_t + gamma lam (1 - done_t) A_{t+1}``, ``A_T = 0``.
    """
    _check_time_major(rewards, values, next_values, terminated, truncated)
    term, done = terminated.bool(), terminated.bool() | truncated.bool()
    not_term = (~term).to(rewards.dtype)
    carry = (~done).to(rewards.dtype) * (gamma * lam)
    delta = rewards + gamma * not_term * next_values - values
    adv = torch.empty_like(delta)
    last = torch.zeros_like(delta[0])
    for t in range(rewards.shape[0] - 1, -1, -1):
        last = delta[t] + carry[t] * last
        adv[t] = last
    return adv


def advantages_and_returns(rewards: torch.Tensor, values: torch.Tensor, next_values: torch.Tensor,
                           terminated: torch.Tensor, truncated: torch.Tensor, gamma: float,
                           gae_lambda: float | None) -> tuple[torch.Tensor, torch.Tensor]:
    """(advantages, returns) of a time-major rollout: GAE (returns = A + V), or with ``gae_lambda`` None
    n-step returns (A = G - V). Arguments as :func:`gae_advantages`."""
    if gae_lambda is None:
        returns = nstep_returns(rewards, next_values, terminated, truncated, gamma)
        return returns - values, returns
    adv = gae_advantages(rewards, values, next_values, terminated, truncated, gamma, gae_lambda)
    return adv, adv + values


def nstep_returns(rewards: torch.Tensor, next_values: torch.Tensor, terminated: torch.Tensor, truncated: torch.Tensor,
                  gamma: float) -> torch.Tensor:
    """Bootstrapped n-step returns (T, ...): each step's discounted rewards up to the episode's end or
    the rollout's end, plus gamma^k V(s') of that last step's next observation unless it terminated."""
    _check_time_major(rewards, next_values, terminated, truncated)
    term, done = terminated.bool(), terminated.bool() | truncated.bool()
    boot = (~term).to(rewards.dtype) * next_values
    ret = torch.empty_like(rewards)
    following = boot[-1]
    for t in range(rewards.shape[0] - 1, -1, -1):
        tail = boot[t] if t == rewards.shape[0] - 1 else torch.where(done[t], boot[t], following)
        following = rewards[t] + gamma * tail
        ret[t] = following
    return ret


# ---------------------------------------------------------------------- network
class ActorCriticNetwork(nn.Module):
    """N independent actor-critics: ``torso`` -> ``policy`` (A logits) and ``value`` (1).

    Args: as :class:`~pursuit_marl.learners.networks.QNetwork` without the duelling options.
    ``forward(view, features, global_map=None)`` -> (logits (N, *, A), value (N, *)).
    """

    def __init__(self, n: int, view_shape: Sequence[int], feature_size: int, num_actions: int, *,
                 torso: str = "mlp", hidden: Sequence[int] = (256, 256), conv_channels: Sequence[int] = (32, 32),
                 conv_dense: int = 256, feature_dense: int = 256, global_shape: Sequence[int] | None = None,
                 global_dense: int = 256, generator: torch.Generator | None = None,
                 device: torch.device | str | None = None) -> None:
        super().__init__()
        self.n, self.num_actions = n, num_actions
        self.torso = build_torso(torso, n, view_shape, feature_size, hidden=hidden, conv_channels=conv_channels,
                                 conv_dense=conv_dense, feature_dense=feature_dense, global_shape=global_shape,
                                 global_dense=global_dense, generator=generator, device=device)
        self.policy = EnsembleLinear(n, self.torso.output_size, num_actions, generator=generator, device=device)
        self.value = EnsembleLinear(n, self.torso.output_size, 1, generator=generator, device=device)

    def forward(self, view: torch.Tensor, features: torch.Tensor,
                global_map: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.torso(view, features, global_map)
        return self.policy(h), self.value(h).squeeze(-1)


# ---------------------------------------------------------------------- config
@dataclass(frozen=True)
class A2CConfig(LearnerConfig):
    """Hyper-parameters of A2C: the fields of :class:`~pursuit_marl.learners.config.LearnerConfig`
    (with A2C's own lr and adam_eps defaults) and these; frozen and validated at construction."""

    lr: float = 7e-4
    """Adam learning rate, in (0, 1]."""
    adam_eps: float = 1e-5
    """Adam epsilon, in (0, 1]."""
    n_steps: int = 5
    """Rollout length: env steps of all worlds per update, >= 1."""
    gae_lambda: float | None = 0.95
    """GAE lambda in [0, 1], or None for plain bootstrapped n-step returns."""
    entropy_coef: float = 0.01
    """Entropy bonus coefficient, >= 0."""
    value_coef: float = 0.5
    """Value loss coefficient, >= 0."""

    def _validate(self):
        need = validate_learner_fields(self, type(self).__name__, dense=("conv_dense", "feature_dense", "global_dense"))
        need(is_int(self.n_steps) and self.n_steps >= 1, "n_steps", "allowed is an integer >= 1")
        need(self.gae_lambda is None or (is_number(self.gae_lambda) and 0 <= self.gae_lambda <= 1), "gae_lambda",
             "allowed is None or a number in [0, 1]")
        for name in ("entropy_coef", "value_coef"):
            v = getattr(self, name)
            need(is_number(v) and v >= 0, name, "allowed is a number >= 0")
        return need  # for subclasses' own checks

    @property
    def algorithm(self) -> str:
        return "a2c"



# ---------------------------------------------------------------------- learner
class A2CLearner(EnsembleLearner):
    """Policy-sampling actors and synchronous n-step actor-critic updates for N agents (module docstring).

    Args: as :class:`~pursuit_marl.learners.base.EnsembleLearner` (``config`` an :class:`A2CConfig`); no replay.

    Attributes: ``net`` (:class:`ActorCriticNetwork`, n_nets members), ``optimizer`` (one Adam
    over the ensemble = n_nets independent Adams), ``rollout_len`` (steps collected),
    ``num_updates``; ``on_policy = True``.
    """

    config_cls = A2CConfig
    on_policy = True

    def __init__(self, config: A2CConfig, **kwargs: Any) -> None:
        super().__init__(config, **kwargs)
        self.net = self._build_network()
        self.optimizer = self.make_optimizer(self.net)
        self._alloc_rollout()

    def _build_network(self) -> nn.Module:
        config = self.config
        return self.build_ensemble(lambda n, g: ActorCriticNetwork(
            n, self.view_shape, self.feature_size, self.num_actions, torso=config.torso, hidden=config.hidden,
            conv_channels=config.conv_channels, conv_dense=config.conv_dense, feature_dense=config.feature_dense,
            global_shape=self.input_global_shape, global_dense=config.global_dense, generator=g))

    def _alloc_rollout(self) -> None:
        T, n, R, dev = self.config.n_steps, self.n_nets, self.rows, self.device
        self._view = torch.zeros(T, n, R, *self.view_shape, dtype=torch.uint8, device=dev)
        self._feat = torch.zeros(T, n, R, self.feature_size, dtype=torch.float32, device=dev)
        self._final_view = torch.zeros_like(self._view)
        self._final_feat = torch.zeros_like(self._feat)
        self._action = torch.zeros(T, n, R, dtype=torch.int64, device=dev)
        self._reward = torch.zeros(T, n, R, dtype=torch.float32, device=dev)
        self._term = torch.zeros(T, self.num_runs, R, dtype=torch.bool, device=dev)  # per run: its members share them
        self._trunc = torch.zeros(T, self.num_runs, R, dtype=torch.bool, device=dev)
        if self.global_shape is not None:
            W = self.num_envs * self.num_runs
            self._global = torch.zeros(T, W, *self.global_shape, dtype=torch.uint8, device=dev)
            self._final_global = torch.zeros_like(self._global)
        self.rollout_len = 0

    # ------------------------------------------------------------------ acting
    @torch.no_grad()
    def policy(self, view: torch.Tensor, features: torch.Tensor,
               global_map: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Action probabilities (E, N, A) and values (E, N) for env observations."""
        e = self.layout.check_obs(view, features)
        logits, value = self.net(self.layout.to_nets(view), self.layout.to_nets(features),
                                 self.layout.global_to_nets(global_map, e))
        per_run = e // self.num_runs
        return self.layout.from_nets(torch.softmax(logits, dim=-1), per_run), self.layout.from_nets(value, per_run)

    def action_probs(self, view: torch.Tensor, features: torch.Tensor,
                     global_map: torch.Tensor | None = None) -> torch.Tensor:
        """Action probabilities (E, N, A): what :meth:`act` samples from."""
        return self.policy(view, features, global_map)[0]

    @torch.no_grad()
    def act(self, view: torch.Tensor, features: torch.Tensor, epsilon: float | torch.Tensor,
            global_map: torch.Tensor | None = None) -> torch.Tensor:
        """Actions (E, N) int64: sampled from the policy where epsilon > 0, its argmax where epsilon == 0.

        ``epsilon``: a float or a tensor broadcastable to (E, N); only whether it is 0 matters.
        Each call is one draw of every run's acting stream (E*N uniforms).
        """
        probs = self.action_probs(view, features, global_map)
        e = probs.shape[0]
        u = self.act_draws.uniform(e // self.num_runs * self.num_agents).reshape(e, self.num_agents, 1)
        sampled = (probs.cumsum(dim=-1) < u).sum(dim=-1).clamp(max=self.num_actions - 1)
        greedy = torch.as_tensor(epsilon, device=self.device) == 0
        return torch.where(greedy, probs.argmax(dim=-1), sampled)

    # ------------------------------------------------------------------ rollout
    def observe(self, step: Transition) -> None:
        """Append one env step (a :class:`~pursuit_marl.learners.transition.Transition` in the env's layout) to
        the rollout.

        The step's bootstrap observation is ``final_*`` (the env's ``info.final_obs``, equal to
        ``next_*`` where no episode ended); None means no episode ended and ``next_*`` is used.
        """
        if self.rollout_len >= self.config.n_steps:
            raise RuntimeError(f"the rollout already holds n_steps={self.config.n_steps} steps: call update() first")
        e = self._check_worlds(step.view, step.features)
        self.layout.check_obs(step.next_view, step.next_features)
        done = step.terminated.bool() | step.truncated.bool()
        final_view, final_features, final_global_map = step.final_view, step.final_features, step.final_global_map
        if final_view is None or final_features is None:
            if bool(done.any()):
                raise ValueError("an episode ended at this step: pass final_view and final_features (the env's info.final_obs)")
            final_view, final_features, final_global_map = step.next_view, step.next_features, step.next_global_map
        if self.global_shape is not None and final_global_map is None:
            final_global_map = step.next_global_map
        lay, t = self.layout, self.rollout_len
        self._view[t] = lay.to_nets(step.view)
        self._feat[t] = lay.to_nets(step.features)
        self._final_view[t] = lay.to_nets(final_view)
        self._final_feat[t] = lay.to_nets(final_features)
        self._action[t] = lay.to_nets(step.actions).long()
        self._reward[t] = lay.to_nets(self.learned_rewards(step.rewards)).float()
        self._term[t] = lay.run_rows(step.terminated.bool())
        self._trunc[t] = lay.run_rows(step.truncated.bool()) & ~self._term[t]
        if self.global_shape is not None:
            for name, g in (("global_map", step.global_map), ("final_global_map", final_global_map)):
                if g is None or tuple(g.shape) != (e, *self.global_shape):
                    raise ValueError(f"{name} must be (E={e}, {self.global_shape}), got {None if g is None else tuple(g.shape)}")
            self._global[t] = step.global_map.to(self.device)
            self._final_global[t] = final_global_map.to(self.device)
        self.rollout_len += 1

    def ready(self) -> bool:
        """True when the rollout holds ``n_steps`` steps (time for :meth:`update`)."""
        return self.rollout_len >= self.config.n_steps

    def break_streams(self) -> None:
        """The worlds were reset outside the step loop: the rollout's last step ends its episodes (as truncated)."""
        if self.rollout_len > 0:
            t = self.rollout_len - 1
            self._trunc[t] = ~self._term[t]

    # ------------------------------------------------------------------ learning
    def _global_rows(self, g_TW: torch.Tensor) -> torch.Tensor:
        """(T, S * E, Cg, H, W) -> (n_nets, T, rows, Cg, H, W)."""
        T, W = g_TW.shape[:2]
        return torch.stack([self.layout.global_to_nets(g_TW[t], W) for t in range(T)], dim=1)

    def _member_flags(self, flags_TSR: torch.Tensor) -> torch.Tensor:
        """Per-run flags (T, S, R) as per-member (T, n_nets, R)."""
        return flags_TSR.repeat_interleave(self.members_per_run, dim=1)

    def loss(self) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Per-network losses (n_nets,) on the collected rollout, and detached diagnostics."""
        cfg, T = self.config, self.rollout_len
        if T == 0:
            raise RuntimeError("the rollout is empty: observe steps before update()")

        def nets(x: torch.Tensor) -> torch.Tensor:  # (T, n, R, ...) -> (n, T, R, ...)
            return x[:T].transpose(0, 1)

        g = g_final = None
        if self.global_shape is not None:
            g, g_final = self._global_rows(self._global[:T]), self._global_rows(self._final_global[:T])
        with forward_precision(cfg.precision, self.device):
            logits, values = self.net(nets(self._view), nets(self._feat), g)  # (n, T, R, A), (n, T, R)
            with torch.no_grad():
                _, next_values = self.net(nets(self._final_view), nets(self._final_feat), g_final)
        logits, values, next_values = logits.float(), values.float(), next_values.float()
        with torch.no_grad():
            # time-major (T, n, R) for the return formulas; a run's members share its flags
            term, trunc = self._member_flags(self._term[:T]), self._member_flags(self._trunc[:T])
            v_tm, nv_tm, r_tm = values.detach().transpose(0, 1), next_values.transpose(0, 1), self._reward[:T]
            adv, returns = advantages_and_returns(r_tm, v_tm, nv_tm, term, trunc, cfg.gamma, cfg.gae_lambda)
            adv, returns = adv.transpose(0, 1), returns.transpose(0, 1)  # (n, T, R)
        logp_all = torch.log_softmax(logits, dim=-1)
        logp = logp_all.gather(-1, nets(self._action).unsqueeze(-1)).squeeze(-1)
        entropy = -(logp_all.exp() * logp_all).sum(dim=-1)
        policy_loss = -(adv * logp).mean(dim=(1, 2))
        value_loss = (returns - values).square().mean(dim=(1, 2))
        ent = entropy.mean(dim=(1, 2))
        per = policy_loss + cfg.value_coef * value_loss - cfg.entropy_coef * ent
        info = {"policy_loss": policy_loss.detach(), "value_loss": value_loss.detach(), "entropy": ent.detach(),
                "value_mean": values.detach().mean(dim=(1, 2)), "return_mean": returns.mean(dim=(1, 2))}
        return per, info

    def update(self) -> dict[str, torch.Tensor]:
        """One gradient step of every network on the collected rollout, which is then cleared.

        Returns detached (n_nets,) tensors: ``loss``, ``policy_loss``, ``value_loss``, ``entropy``,
        ``value_mean``, ``return_mean`` and, with ``grad_clip``, ``grad_norm`` (before clipping).
        """
        per, info = self.loss()
        out = {"loss": per.detach(), **info, **self.gradient_step(per)}
        self.rollout_len = 0
        return out

    # ------------------------------------------------------------------ state
    def state_dict(self, run: int = 0, include_replay: bool = False) -> dict[str, torch.Tensor]:
        """Run ``run``'s state as a flat dict of plain tensors: ``online.*`` (the network), ``optim.*``,
        ``counters.*`` and the run's part of the rollout collected so far (``rollout.*``: its ``rollout.len``
        steps; a rollout that spans two games, when ``n_steps`` does not divide the game's length, goes
        on after a resume as it would have). ``include_replay`` changes nothing: the rollout is always in."""
        out = {**self.network_tensors("online", self.net, run), **self.optimizer_tensors(self.net, run),
               **self._counter_tensors(run)}
        for name, t in self._run_rollout(run).items():
            out[f"rollout.{name}"] = t.clone()
        out["rollout.len"] = torch.tensor(self.rollout_len, dtype=torch.int64)
        return out

    def _run_rollout(self, run: int) -> dict[str, torch.Tensor]:
        """Run ``run``'s block of each rollout tensor, over the steps collected (views)."""
        self.members(run)  # range check
        T, E = self.rollout_len, self.num_envs
        names = ["view", "feat", "final_view", "final_feat", "action", "reward"]
        out = {n: getattr(self, "_" + n)[:T, run * self.members_per_run:(run + 1) * self.members_per_run]
               for n in names}
        out.update({n: getattr(self, "_" + n)[:T, run:run + 1] for n in ("term", "trunc")})  # one row per run
        if self.global_shape is not None:
            out.update({n: getattr(self, "_" + n)[:T, run * E:(run + 1) * E] for n in ("global", "final_global")})
        return out

    def load_state_dict(self, learner_state: dict[str, torch.Tensor], run: int = 0) -> None:
        """Restore what :meth:`state_dict` returned (same config and shapes) into run ``run``."""
        self.load_network_tensors("online", self.net, learner_state, run)
        self.load_optimizer_tensors(self.net, learner_state, run)
        self._load_counters(learner_state, run)
        self.rollout_len = int(learner_state["rollout.len"]) if "rollout.len" in learner_state else 0
        slots = self._run_rollout(run)
        saved = {name: learner_state.get(f"rollout.{name}") for name in slots}
        if any(src is None or tuple(src.shape) != tuple(t.shape) for src, t in zip(saved.values(), slots.values())):
            # a learner built to play (other worlds, as evaluation builds it), or a checkpoint of a version
            # without rollouts: no rollout to go on with. A resume has the run's own shapes, so it never is here.
            self.rollout_len = 0
            return
        for name, t in slots.items():
            t.copy_(saved[name])
