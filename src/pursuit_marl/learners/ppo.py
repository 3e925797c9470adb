"""PPO for N agents: IPPO (each agent's critic on its own view) and MAPPO (a centralised critic).

Each agent acts by sampling its own policy pi(a | o_i) on its own partial view (as A2C does
here: :meth:`PPOLearner.act` samples wherever epsilon > 0 and takes the most probable action
where it is 0). The learner keeps the last ``n_steps`` env steps of all E worlds, as A2C
does (:meth:`~pursuit_marl.learners.a2c.A2CLearner.observe`; :meth:`ready` when full), then
:meth:`PPOLearner.update` computes, with the rollout's policy and critic,

    log pi_old(a_t | o_t), V(s_t), V(s'_t)   (s'_t: the step's next observation, the final one where it ended)
    A_t by GAE (gae_lambda; None: n-step returns), G_t = A_t + V(s_t)

(:func:`~pursuit_marl.learners.a2c.advantages_and_returns`: terminated stops bootstrapping,
truncated bootstraps from the final observation), and takes ``epochs`` passes over the
rollout's T x E samples of each agent, each pass in ``minibatches`` minibatches of a fresh
random permutation (drawn from the run's own counter-based stream, so a run permutes alike
alone or in a group), one gradient step per minibatch on

    L = -mean(min(rho_t A_t, clip(rho_t, 1 - clip_coef, 1 + clip_coef) A_t))
        + value_coef * L_V - entropy_coef * mean(H(pi(. | o_t))),
    rho_t = pi(a_t | o_t) / pi_old(a_t | o_t)

with A_t normalised over the minibatch (``norm_advantages``: zero mean, unit population
std). A_t, G_t and pi_old carry no gradient. The critic's part follows MAPPO's code (Yu et al.
2022, ``r_mappo.py``), each piece a setting:

- ``value_norm`` (MAPPO's ValueNorm, :class:`ValueNorm`): the critic predicts returns in
  normalised units; running statistics of the returns (updated with each minibatch's G_t
  before its loss) normalise the target, G~_t = (G_t - mu) / sigma, and de-normalise the
  critic's outputs where advantages and returns are computed. Without it G~_t = G_t.
- ``value_clip`` (c): L_V = mean(max((G~_t - v)^2, (G~_t - v_clip)^2)), v_clip = v_old +
  clip(v - v_old, -c, c), v_old the critic's output when the rollout was collected; without
  it L_V = mean((G~_t - v)^2).
- ``clip_separately``: ``grad_clip`` bounds the actor's and the critic's gradient norms each on
  its own (one clip over both lets the critic's gradient, hundreds of times the actor's at
  this game's reward scale, shrink the actor's step to nothing).

Actor and critic are separate networks (the DQN family's mlp/conv torso and a linear head
each), as in EPyMARL's, JaxMARL's and CleanRL's PPO. The critic (``critic``, fixed by the
algorithm's name):

``"local"`` (IPPO, de Witt et al. 2020)
    V(o_i) on the agent's own view and features.
``"global"`` (MAPPO, Yu et al. 2022)
    V(o_i, s): the agent's view and features plus the global map ``env.global_map()`` (MAPPO's
    "agent-specific global state"), used in training only; the agents still act on their
    own views.

Rewards: each agent's own by default; ``team_reward`` (a setting of every learner) trains every
agent on the sum of its team's rewards (the cooperative setting of the original papers).

Parameter sharing (``mode``): ``"centralised"`` (default, as in the IPPO and MAPPO papers
and EPyMARL) shares one actor and one critic among a run's agents, over all its agents'
rows, the one-hot agent index in the features telling them apart; ``"distributed"`` gives
every agent its own actor, critic, Adam and gradient clipping.

Shapes: E worlds, N agents, T rollout steps, R rows per member and step (E distributed,
E x N shared), K = T x R samples per member, A actions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import torch
from torch import nn

from ..checks import is_int, is_number
from ..errors import ConfigError
from .a2c import A2CConfig, A2CLearner, advantages_and_returns
from .base import AgentLayout
from .ensemble import EnsembleLinear, clip_grad_norm_per_member_
from .networks import build_torso
from .precision import forward_precision
from .seeding import DrawStream, stream_keys

__all__ = ["CRITICS", "PPOConfig", "PPOLearner", "PPONetwork", "ValueNorm", "clipped_policy_loss", "clipped_value_loss",
           "normalise_advantages"]

CRITICS = ("local", "global")


@dataclass(frozen=True)
class PPOConfig(A2CConfig):
    """Hyper-parameters of IPPO and MAPPO: A2C's (rollout, GAE, loss weights) with the defaults below, and
    PPO's own. Defaults follow JaxMARL's and CleanRL's PPO (clip 0.2, 4 epochs of 4 minibatches, grad
    norm 0.5, lambda 0.95); frozen and validated at construction."""

    critic: str = "local"
    """Critic input: 'local' (IPPO: the agent's own view) or 'global' (MAPPO: its view and the global map); set by --algo."""
    mode: str = "centralised"
    """'centralised' (one actor and one critic shared by the agents, as IPPO and MAPPO) or 'distributed' (one each)."""
    lr: float = 5e-4
    """Adam learning rate, in (0, 1]."""
    grad_clip: float | None = 0.5
    """Max L2 gradient norm per network member (None: no clipping), > 0."""
    n_steps: int = 100
    """Rollout length: env steps of all worlds per update, >= 1 (a divisor of the game's length keeps rollouts within games)."""
    epochs: int = 4
    """PPO: passes over each rollout, >= 1."""
    minibatches: int = 4
    """PPO: minibatches per pass (one gradient step each), 1 .. n_steps x rows."""
    clip_coef: float = 0.2
    """PPO: probability-ratio clip range epsilon, in (0, 1]."""
    norm_advantages: bool = True
    """PPO: normalise advantages over each minibatch (zero mean, unit std)."""
    value_norm: bool = True
    """PPO: the critic learns returns normalised by their running mean and std (MAPPO's ValueNorm, beta 0.99999)."""
    value_clip: float | None = 0.2
    """PPO: clip each value update to this distance from the rollout's value, taking the larger loss (MAPPO's), or None; > 0."""
    clip_separately: bool = True
    """PPO: grad_clip bounds the actor's and the critic's gradients each on its own (MAPPO's code), not as one."""

    def _validate(self):
        need = super()._validate()
        need(self.critic in CRITICS, "critic", f"allowed is one of {CRITICS}")
        for name in ("epochs", "minibatches"):
            need(is_int(getattr(self, name)) and getattr(self, name) >= 1, name, "allowed is an integer >= 1")
        need(is_number(self.clip_coef) and 0 < self.clip_coef <= 1, "clip_coef", "allowed is 0 < clip_coef <= 1")
        for name in ("norm_advantages", "value_norm", "clip_separately"):
            need(isinstance(getattr(self, name), bool), name, "allowed is True or False")
        need(self.value_clip is None or (is_number(self.value_clip) and self.value_clip > 0), "value_clip",
             "allowed is None or a number > 0")
        return need

    @property
    def algorithm(self) -> str:
        return "mappo" if self.critic == "global" else "ippo"


# ---------------------------------------------------------------------- the loss's pieces
def normalise_advantages(adv: torch.Tensor) -> torch.Tensor:
    """Advantages (n, m) shifted and scaled to zero mean and unit population std per row (a row of one
    sample becomes 0)."""
    mean = adv.mean(dim=1, keepdim=True)
    std = adv.std(dim=1, keepdim=True, correction=0)
    return (adv - mean) / (std + 1e-8)


def clipped_policy_loss(logp: torch.Tensor, logp_old: torch.Tensor, adv: torch.Tensor, clip_coef: float) -> torch.Tensor:
    """PPO's clipped surrogate loss per row (n,) of samples (n, m): -mean(min(rho A, clip(rho) A))."""
    ratio = torch.exp(logp - logp_old)
    clipped = ratio.clamp(1.0 - clip_coef, 1.0 + clip_coef)
    return -torch.minimum(ratio * adv, clipped * adv).mean(dim=1)


def clipped_value_loss(values: torch.Tensor, values_old: torch.Tensor, targets: torch.Tensor,
                       value_clip: float | None) -> torch.Tensor:
    """The critic's loss per row (n,) of samples (n, m): mean((G - v)^2), or with ``value_clip`` c
    mean(max((G - v)^2, (G - v_old - clip(v - v_old, -c, c))^2)) (MAPPO's clipped value loss)."""
    loss = (targets - values).square()
    if value_clip is not None:
        clipped = values_old + (values - values_old).clamp(-value_clip, value_clip)
        loss = torch.maximum(loss, (targets - clipped).square())
    return loss.mean(dim=1)


class ValueNorm:
    """Running mean and std of each network member's returns (MAPPO's ValueNorm, ``valuenorm.py``).

    Per member (n,): exponential moving averages of the mean and the mean square of the returns, with
    weight ``beta`` per update (one update per minibatch), debiased as Adam's moments are: mu = m / d,
    sigma^2 = max(s / d - mu^2, 1e-2), d the moving average of 1 (0 before any update, read as at
    least ``eps``). Kept in float64; a member's statistics depend on its own returns only.
    """

    def __init__(self, n: int, device: torch.device, beta: float = 0.99999, eps: float = 1e-5) -> None:
        self.beta, self.eps = beta, eps
        self.mean = torch.zeros(n, dtype=torch.float64, device=device)
        self.mean_sq = torch.zeros(n, dtype=torch.float64, device=device)
        self.debias = torch.zeros(n, dtype=torch.float64, device=device)

    def update(self, returns: torch.Tensor) -> None:
        """Fold each member's returns (n, m) into its statistics."""
        x = returns.detach().double()
        w = self.beta
        self.mean.mul_(w).add_(x.mean(dim=1) * (1.0 - w))
        self.mean_sq.mul_(w).add_(x.square().mean(dim=1) * (1.0 - w))
        self.debias.mul_(w).add_(1.0 - w)

    def stats(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(mu, sigma) per member, (n, 1) float64."""
        d = self.debias.clamp(min=self.eps)
        mu = self.mean / d
        var = (self.mean_sq / d - mu.square()).clamp(min=1e-2)
        return mu.unsqueeze(1), var.sqrt().unsqueeze(1)

    def normalise(self, x: torch.Tensor) -> torch.Tensor:
        mu, sigma = self.stats()
        return ((x.double() - mu) / sigma).to(x.dtype)

    def denormalise(self, x: torch.Tensor) -> torch.Tensor:
        mu, sigma = self.stats()
        return (x.double() * sigma + mu).to(x.dtype)

    def tensors(self, members: slice) -> dict[str, torch.Tensor]:
        return {f"value_norm.{k}": getattr(self, k)[members].clone() for k in ("mean", "mean_sq", "debias")}

    def load(self, state: dict[str, torch.Tensor], members: slice) -> None:
        for k in ("mean", "mean_sq", "debias"):
            getattr(self, k)[members] = state[f"value_norm.{k}"].to(self.mean.device, torch.float64)


# ---------------------------------------------------------------------- network
class PPONetwork(nn.Module):
    """n independent (actor, critic) pairs: ``actor_torso`` -> ``policy`` (A logits) and ``critic_torso``
    -> ``value`` (1). Torso options as :func:`~pursuit_marl.learners.networks.build_torso`;
    ``actor_global_shape`` / ``critic_global_shape`` add a global-map branch to that torso."""

    def __init__(self, n: int, view_shape: Sequence[int], feature_size: int, num_actions: int, *,
                 torso: str = "mlp", hidden: Sequence[int] = (256, 256), conv_channels: Sequence[int] = (32, 32),
                 conv_dense: int = 256, feature_dense: int = 256, actor_global_shape: Sequence[int] | None = None,
                 critic_global_shape: Sequence[int] | None = None, global_dense: int = 256,
                 generator: torch.Generator | None = None, device: torch.device | str | None = None) -> None:
        super().__init__()
        kw = dict(hidden=hidden, conv_channels=conv_channels, conv_dense=conv_dense, feature_dense=feature_dense,
                  global_dense=global_dense, generator=generator, device=device)
        self.actor_torso = build_torso(torso, n, view_shape, feature_size, global_shape=actor_global_shape, **kw)
        self.policy = EnsembleLinear(n, self.actor_torso.output_size, num_actions, generator=generator, device=device)
        self.critic_torso = build_torso(torso, n, view_shape, feature_size, global_shape=critic_global_shape, **kw)
        self.value = EnsembleLinear(n, self.critic_torso.output_size, 1, generator=generator, device=device)

    def actor_parameters(self) -> list[nn.Parameter]:
        return [*self.actor_torso.parameters(), *self.policy.parameters()]

    def critic_parameters(self) -> list[nn.Parameter]:
        return [*self.critic_torso.parameters(), *self.value.parameters()]

    def logits(self, view: torch.Tensor, features: torch.Tensor, global_map: torch.Tensor | None = None) -> torch.Tensor:
        return self.policy(self.actor_torso(view, features, global_map))

    def values(self, view: torch.Tensor, features: torch.Tensor, global_map: torch.Tensor | None = None,
               global_index: torch.Tensor | None = None) -> torch.Tensor:
        return self.value(self.critic_torso(view, features, global_map, global_index)).squeeze(-1)


# ---------------------------------------------------------------------- learner
class PPOLearner(A2CLearner):
    """IPPO or MAPPO (module docstring): A2C's acting and rollout, PPO's update.

    Args: as :class:`~pursuit_marl.learners.base.EnsembleLearner` (``config`` a :class:`PPOConfig`;
    ``global_shape`` required for MAPPO).

    Attributes: ``net`` (:class:`PPONetwork`, n_nets members), ``optimizer``, ``rollout_len``,
    ``num_updates`` (gradient steps: epochs x minibatches per rollout); ``on_policy = True``.
    """

    config_cls = PPOConfig

    @classmethod
    def needs_global_map(cls, config: PPOConfig) -> bool:
        return config.critic == "global" or bool(config.global_state)

    def __init__(self, config: PPOConfig, **kwargs: Any) -> None:
        super().__init__(config, **kwargs)
        if config.n_steps * self.rows < config.minibatches:
            raise ConfigError(f"PPOConfig.minibatches={config.minibatches} is invalid: a rollout holds "
                              f"n_steps x rows = {config.n_steps * self.rows} samples per network, allowed is at most that.")
        # the minibatch permutations of each run: stream (seed, 4)
        self.minibatch_draws = DrawStream(stream_keys(self.seeds, 4, device=self.device), salt=13)
        self.value_norm = ValueNorm(self.n_nets, self.device) if config.value_norm else None

    def _build_network(self) -> PPONetwork:
        config = self.config
        critic_global = self.global_shape if config.critic == "global" else None
        self.critic_layout = AgentLayout(self.num_runs, self.num_agents, self.centralised, self.view_shape,
                                         self.feature_size, critic_global, self.device)
        return self.build_ensemble(lambda n, g: PPONetwork(
            n, self.view_shape, self.feature_size, self.num_actions, torso=config.torso, hidden=config.hidden,
            conv_channels=config.conv_channels, conv_dense=config.conv_dense, feature_dense=config.feature_dense,
            actor_global_shape=self.input_global_shape, critic_global_shape=critic_global,
            global_dense=config.global_dense, generator=g))

    # ------------------------------------------------------------------ acting
    def action_probs(self, view: torch.Tensor, features: torch.Tensor,
                     global_map: torch.Tensor | None = None) -> torch.Tensor:
        e = self.layout.check_obs(view, features)
        with torch.no_grad():
            logits = self.net.logits(self.layout.to_nets(view), self.layout.to_nets(features),
                                     self.layout.global_to_nets(global_map, e))
        return self.layout.from_nets(torch.softmax(logits, dim=-1), e // self.num_runs)

    @torch.no_grad()
    def policy(self, view: torch.Tensor, features: torch.Tensor,
               global_map: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Action probabilities (E, N, A) and the critic's values (E, N) (MAPPO: pass the global state)."""
        e = self.layout.check_obs(view, features)
        v, f = self.layout.to_nets(view), self.layout.to_nets(features)
        actor_g = self.layout.global_to_nets(global_map if self.input_global_shape else None, e)
        critic_g = self.critic_layout.global_to_nets(global_map if self.critic_layout.global_shape else None, e)
        per_run = e // self.num_runs
        probs = torch.softmax(self.net.logits(v, f, actor_g), dim=-1)
        values = self._in_return_units(self.net.values(v, f, critic_g))
        return self.layout.from_nets(probs, per_run), self.layout.from_nets(values, per_run)

    def _in_return_units(self, critic_out: torch.Tensor) -> torch.Tensor:
        """The critic's outputs (n_nets, ...) as values in return units (de-normalised with ``value_norm``)."""
        if self.value_norm is None:
            return critic_out
        return self.value_norm.denormalise(critic_out.reshape(critic_out.shape[0], -1)).reshape(critic_out.shape)

    # ------------------------------------------------------------------ learning
    def _samples(self, x_TnR: torch.Tensor, T: int) -> torch.Tensor:
        """A rollout tensor (n_steps, n_nets, R, ...) as each member's samples (n_nets, T * R, ...), time-major."""
        x = x_TnR[:T].transpose(0, 1)
        return x.reshape(x.shape[0], T * self.rows, *x.shape[3:])

    def _step_and_world(self, idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The rollout step and the world (within the member's run) of samples ``idx`` (n_nets, m)."""
        t, row = idx // self.rows, idx % self.rows
        return t, (row // self.num_agents if self.centralised else row)  # shared rows: E x N, world-major

    def _global_of(self, g_TW: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        """The global states (n_nets, m, Cg, H, W) of samples ``idx`` (n_nets, m) in 0 .. T * R - 1."""
        t, world = self._step_and_world(idx)
        run = (torch.arange(self.n_nets, device=self.device) // self.members_per_run).unsqueeze(1)
        W = g_TW.shape[1]
        flat = g_TW.reshape(-1, *g_TW.shape[2:])
        return flat[t * W + run * self.num_envs + world]

    def _take(self, x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        """Samples ``idx`` (n, m) of each member's samples x (n, K, ...) -> (n, m, ...)."""
        return x[torch.arange(x.shape[0], device=x.device).unsqueeze(1), idx]

    def _permutations(self, K: int) -> torch.Tensor:
        """(n_nets, K): one random permutation of the K samples per run (its members share it), from one draw
        of each run's minibatch stream."""
        keys = self.minibatch_draws.keys(K)  # (S, K) 32-bit
        perm = torch.argsort(keys, dim=1, stable=True)
        return perm.repeat_interleave(self.members_per_run, dim=0)

    def _critic_inputs(self, T: int, idx: torch.Tensor, final: bool) -> dict[str, torch.Tensor]:
        """The critic's global inputs for samples ``idx`` (n_nets, m): per sample, or, where the samples
        outnumber the rollout's T x E (world, step) states (shared networks: N rows per world), every state
        of the member's run once and each sample's index into them."""
        if self.critic_layout.global_shape is None:
            return {}
        g_TW = (self._final_global if final else self._global)[:T]
        E = self.num_envs
        if T * E >= idx.shape[1]:
            return {"global_map": self._global_of(g_TW, idx)}
        t, world = self._step_and_world(idx)
        per_run = g_TW.reshape(T, self.num_runs, E, *g_TW.shape[2:]).transpose(0, 1)  # (S, T, E, ...)
        states = per_run.reshape(self.num_runs, T * E, *g_TW.shape[2:])
        return {"global_map": states.repeat_interleave(self.members_per_run, dim=0), "global_index": t * E + world}

    def _actor_global(self, T: int, idx: torch.Tensor) -> torch.Tensor | None:
        return None if self.input_global_shape is None else self._global_of(self._global[:T], idx)

    def prepare(self) -> dict[str, torch.Tensor]:
        """The rollout as each member's samples (n_nets, K, ...), with log pi_old, advantages and returns."""
        cfg, T = self.config, self.rollout_len
        if T == 0:
            raise RuntimeError("the rollout is empty: observe steps before update()")
        if T * self.rows < cfg.minibatches:
            raise RuntimeError(f"the rollout holds {T * self.rows} samples per network, fewer than "
                               f"minibatches={cfg.minibatches}: observe more steps before update()")
        K = T * self.rows
        every = torch.arange(K, device=self.device).expand(self.n_nets, K)
        data = {"view": self._samples(self._view, T), "feat": self._samples(self._feat, T),
                "action": self._samples(self._action, T), "index": every}
        with torch.no_grad(), forward_precision(cfg.precision, self.device):
            logits = self.net.logits(data["view"], data["feat"], self._actor_global(T, every)).float()
            values = self.net.values(data["view"], data["feat"], **self._critic_inputs(T, every, False)).float()
            next_values = self.net.values(self._samples(self._final_view, T), self._samples(self._final_feat, T),
                                          **self._critic_inputs(T, every, True)).float()
        data["logp_old"] = torch.log_softmax(logits, dim=-1).gather(-1, data["action"].unsqueeze(-1)).squeeze(-1)
        data["value_old"] = values  # the critic's own units: what value clipping measures from
        values, next_values = self._in_return_units(values), self._in_return_units(next_values)
        time_major = lambda x: x.reshape(self.n_nets, T, self.rows).transpose(0, 1)  # (n, K) -> (T, n, R)
        term, trunc = self._member_flags(self._term[:T]), self._member_flags(self._trunc[:T])
        adv, ret = advantages_and_returns(self._reward[:T], time_major(values), time_major(next_values), term, trunc,
                                          cfg.gamma, cfg.gae_lambda)
        data["advantage"] = adv.transpose(0, 1).reshape(self.n_nets, K)
        data["return"] = ret.transpose(0, 1).reshape(self.n_nets, K)
        data["value"] = values
        return data

    def minibatch_loss(self, data: dict[str, torch.Tensor], idx: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Per-network PPO losses (n_nets,) on samples ``idx`` (n_nets, m) of :meth:`prepare`'s data, and
        detached diagnostics."""
        cfg, T = self.config, self.rollout_len
        take = lambda name: self._take(data[name], idx)
        view, feat, action = take("view"), take("feat"), take("action")
        with forward_precision(cfg.precision, self.device):
            logits = self.net.logits(view, feat, self._actor_global(T, idx)).float()
            values = self.net.values(view, feat, **self._critic_inputs(T, idx, False)).float()
        logp_all = torch.log_softmax(logits, dim=-1)
        logp = logp_all.gather(-1, action.unsqueeze(-1)).squeeze(-1)
        adv = take("advantage")
        if cfg.norm_advantages:
            adv = normalise_advantages(adv)
        logp_old = take("logp_old")
        policy_loss = clipped_policy_loss(logp, logp_old, adv, cfg.clip_coef)
        target = take("return") if self.value_norm is None else self.value_norm.normalise(take("return"))
        value_loss = clipped_value_loss(values, take("value_old"), target, cfg.value_clip)
        entropy = -(logp_all.exp() * logp_all).sum(dim=-1).mean(dim=1)
        per = policy_loss + cfg.value_coef * value_loss - cfg.entropy_coef * entropy
        with torch.no_grad():
            log_ratio = logp - logp_old
            info = {"policy_loss": policy_loss, "value_loss": value_loss, "entropy": entropy,
                    "approx_kl": (log_ratio.exp() - 1 - log_ratio).mean(dim=1),
                    "clip_fraction": ((log_ratio.exp() - 1).abs() > cfg.clip_coef).float().mean(dim=1)}
        return per, {k: v.detach() for k, v in info.items()}

    def update(self) -> dict[str, torch.Tensor]:
        """``epochs`` x ``minibatches`` gradient steps of every network on the collected rollout, which is then
        cleared.

        Returns detached (n_nets,) means over the gradient steps: ``loss``, ``policy_loss``, ``value_loss``
        (in the critic's units), ``entropy``, ``approx_kl``, ``clip_fraction``, and ``value_mean`` /
        ``return_mean`` of the rollout (return units); with ``grad_clip``, ``grad_norm`` (before clipping; with
        ``clip_separately`` also ``actor_grad_norm`` and ``critic_grad_norm``).
        """
        cfg = self.config
        data = self.prepare()
        K = data["action"].shape[1]
        sums: dict[str, torch.Tensor] = {}
        steps = 0
        for _ in range(cfg.epochs):
            for idx in self._permutations(K).tensor_split(cfg.minibatches, dim=1):
                if self.value_norm is not None:  # MAPPO's order: the statistics take the minibatch's returns first
                    self.value_norm.update(self._take(data["return"], idx))
                per, info = self.minibatch_loss(data, idx)
                info = {"loss": per.detach(), **info, **self.gradient_step(per)}
                for k, v in info.items():
                    sums[k] = sums[k] + v if k in sums else v
                steps += 1
        self.rollout_len = 0
        out = {k: v / steps for k, v in sums.items()}
        out.update(value_mean=data["value"].mean(dim=1), return_mean=data["return"].mean(dim=1))
        return out

    def clip_gradients(self, groups: int) -> dict[str, torch.Tensor]:
        """With ``clip_separately``, the actor's and the critic's gradients each clipped to ``grad_clip`` on
        their own (per member); else as one (the base class's)."""
        if not self.config.clip_separately:
            return super().clip_gradients(groups)
        actor = clip_grad_norm_per_member_(self.net.actor_parameters(), groups, self.config.grad_clip)
        critic = clip_grad_norm_per_member_(self.net.critic_parameters(), groups, self.config.grad_clip)
        return {"grad_norm": torch.hypot(actor, critic), "actor_grad_norm": actor, "critic_grad_norm": critic}

    # ------------------------------------------------------------------ state
    def state_dict(self, run: int = 0, include_replay: bool = False) -> dict[str, torch.Tensor]:
        """A2C's, and the value normaliser's statistics of the run's members (``value_norm.*``)."""
        out = super().state_dict(run, include_replay)
        if self.value_norm is not None:
            out.update(self.value_norm.tensors(self.members(run)))
        return out

    def load_state_dict(self, learner_state: dict[str, torch.Tensor], run: int = 0) -> None:
        super().load_state_dict(learner_state, run)
        if self.value_norm is not None and "value_norm.mean" in learner_state:  # saved without it: fresh statistics
            self.value_norm.load(learner_state, self.members(run))

    def _counter_tensors(self, run: int) -> dict[str, torch.Tensor]:
        return {**super()._counter_tensors(run),
                "counters.minibatch_draws": torch.tensor(self.minibatch_draws.counter, dtype=torch.int64),
                "counters.minibatch_key": self.minibatch_draws.key[run].clone()}

    def _load_counters(self, learner_state: dict[str, torch.Tensor], run: int) -> None:
        super()._load_counters(learner_state, run)
        self.minibatch_draws.counter = int(learner_state["counters.minibatch_draws"])
        self.minibatch_draws.key[run] = learner_state["counters.minibatch_key"].to(self.minibatch_draws.key.device)
