"""The base of every learner: N agents' networks as one ensemble, for one run or a run group.

An :class:`EnsembleLearner` holds its networks as ensembles whose parameters carry a
leading *member* axis: one member per agent in distributed mode, one shared member in
centralised mode. A learner can hold the members of S runs (seeds) at once - a *run
group* - with members ordered (run, agent): the member axis is S x N (distributed) or S
(centralised). Everything that belongs to a run stays its own: its members' initial
weights (drawn from the run's own seed, exactly as a run alone draws them), its replay
memories and sampling streams, its exploration draws, its Adam state (Adam is
element-wise; each run's block is stepped as a tensor of its own, see
:mod:`~pursuit_marl.learners.optim`), its gradient clipping (per member). Losses are summed over members before
backward, so no gradient crosses members. A group therefore computes, for each run, what
that run alone computes (``tests/test_run_groups.py`` checks it bit for bit).

Env tensors have a leading world axis of S x E worlds, run-major (the E worlds of run 0,
then run 1, ...); :class:`AgentLayout` moves them to the members' layout and back.

:class:`ReplayQLearner` adds what the replay-based Q learners (DQN family, DRQN) share:
the target networks and their periodic sync, and the replay memory in the checkpoint.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from typing import Any, Callable, ClassVar, Sequence

import torch
from torch import nn

from ..checks import is_int
from ..errors import ConfigError
from ..deprecations import warn_renamed
from .config import LearnerConfig
from .ensemble import clip_grad_norm_per_member_
from .optim import MemberAdam
from .seeding import DrawStream, make_generator, stream_keys
from .transition import Transition

__all__ = ["EnsembleLearner", "ReplayQLearner", "AgentLayout", "ADAM_STATE"]

ADAM_STATE = ("step", "exp_avg", "exp_avg_sq")


# ---------------------------------------------------------------------- env <-> members
class AgentLayout:
    """Moves env tensors (S * E, N, ...) to the members' layout (n_nets, rows, ...) and back.

    Distributed: n_nets = S * N members (run, agent), rows = E worlds of the member's run.
    Centralised: n_nets = S members (one per run), rows = E * N, world-major.
    Per-world tensors (S * E, ...) become per-run (S, streams, ...) for the replay memories,
    whose streams are the rows.
    """

    def __init__(self, num_runs: int, num_agents: int, centralised: bool, view_shape: Sequence[int],
                 feature_size: int, global_shape: Sequence[int] | None, device: torch.device) -> None:
        self.num_runs, self.num_agents, self.centralised, self.device = num_runs, num_agents, centralised, device
        self.view_shape, self.feature_size = tuple(view_shape), feature_size
        self.global_shape = None if global_shape is None else tuple(global_shape)

    def to_nets(self, x: torch.Tensor) -> torch.Tensor:
        """(S * E, N, ...) -> (n_nets, rows, ...)."""
        x = x.to(self.device)
        S, N = self.num_runs, self.num_agents
        e = x.shape[0] // S
        if self.centralised:
            return x.reshape(S, e * N, *x.shape[2:])
        if S == 1:
            return x.transpose(0, 1)
        return x.reshape(S, e, N, *x.shape[2:]).transpose(1, 2).reshape(S * N, e, *x.shape[2:])

    def from_nets(self, y: torch.Tensor, e: int) -> torch.Tensor:
        """(n_nets, rows, ...) -> (S * E, N, ...) for E worlds per run."""
        S, N = self.num_runs, self.num_agents
        if self.centralised:
            return y.reshape(S * e, N, *y.shape[2:])
        if S == 1:
            return y.transpose(0, 1)
        return y.reshape(S, N, e, *y.shape[2:]).transpose(1, 2).reshape(S * e, N, *y.shape[2:])

    def run_rows(self, x_W: torch.Tensor) -> torch.Tensor:
        """A per-world tensor (S * E, ...) as per-run rows (S, rows, ...) (flags of the replay streams)."""
        x_W = x_W.to(self.device)
        x = x_W.reshape(self.num_runs, -1, *x_W.shape[1:])
        return x.repeat_interleave(self.num_agents, dim=1) if self.centralised else x

    def global_to_nets(self, g: torch.Tensor | None, worlds: int) -> torch.Tensor | None:
        """The global state (S * E, Cg, H, W) as every member's input (n_nets, rows, Cg, H, W)."""
        if self.global_shape is None:
            if g is not None:
                raise ValueError("global_map given but the learner was built without global_state=True")
            return None
        if g is None or tuple(g.shape) != (worlds, *self.global_shape):
            raise ValueError(f"global_map must be (E={worlds}, {self.global_shape}), got {None if g is None else tuple(g.shape)}")
        g = g.to(self.device)
        S, N = self.num_runs, self.num_agents
        e = worlds // S
        if self.centralised:  # each of a world's N rows sees its world's state
            return g.reshape(S, e, 1, *g.shape[1:]).expand(S, e, N, *g.shape[1:]).reshape(S, e * N, *g.shape[1:])
        return g.reshape(S, 1, e, *g.shape[1:]).expand(S, N, e, *g.shape[1:]).reshape(S * N, e, *g.shape[1:])

    def global_to_memory(self, g: torch.Tensor | None) -> torch.Tensor | None:
        """The global state (S * E, ...) per run and stream (S, streams, ...), or None."""
        if g is None or self.global_shape is None:
            return g
        return self.run_rows(g)

    def to_memory(self, step: Transition) -> Transition:
        """A step in the env's layout (:class:`Transition`, (S * E, N, ...)) in the memories' (M, streams, ...):
        per-agent fields per member, the flags and global maps per run."""
        opt = (lambda x: None if x is None else self.to_nets(x))
        return Transition(
            self.to_nets(step.view), self.to_nets(step.features), self.to_nets(step.actions), self.to_nets(step.rewards),
            self.run_rows(step.terminated.bool()), self.run_rows(step.truncated.bool()),
            self.to_nets(step.next_view), self.to_nets(step.next_features), opt(step.final_view),
            opt(step.final_features), self.global_to_memory(step.global_map), self.global_to_memory(step.next_global_map),
            self.global_to_memory(step.final_global_map))

    def check_obs(self, view: torch.Tensor, feat: torch.Tensor) -> int:
        """The number of worlds (S * E) of env observations, after checking their shapes."""
        e = view.shape[0]
        if tuple(view.shape) != (e, self.num_agents, *self.view_shape) or tuple(feat.shape) != (e, self.num_agents, self.feature_size):
            raise ValueError(
                f"expected view (E, N={self.num_agents}, {self.view_shape}) and features (E, N, {self.feature_size}), "
                f"got {tuple(view.shape)} and {tuple(feat.shape)}"
            )
        if e % self.num_runs:
            raise ValueError(f"observations of {e} worlds do not split into {self.num_runs} runs")
        return e


# ---------------------------------------------------------------------- the base class
def _taking_old_arguments(observe: Callable) -> Callable:
    """``observe(step)``, also called the old way, ``observe(view, features, actions, rewards, terminated, truncated,
    next_view, next_features, final_view, final_features, global_map=..., ...)``: a Transition of those, with a
    warning (the fields are in that order)."""

    @functools.wraps(observe)
    def taking(self, *args, **kwargs):
        if len(args) == 1 and not kwargs and isinstance(args[0], Transition):
            return observe(self, args[0])
        if not args and set(kwargs) == {"step"}:
            return observe(self, kwargs["step"])
        warn_renamed(f"{type(self).__name__}.observe(view, features, actions, ...)",
                     f"{type(self).__name__}.observe(Transition(view, features, actions, ...))")
        return observe(self, Transition(*args, **kwargs))

    return taking


class EnsembleLearner:
    """What every learner shares (see the module docstring).

    Args (keyword-only after ``config``):
        config: the learner's config (an instance of the subclass's ``config_cls``).
        num_agents: N >= 1 agents acting in each world.
        num_envs: E >= 1 worlds per run stepped together (fixes the replay streams).
        view_shape: (C, h, w) of one agent's view. feature_size: F. num_actions: A >= 2.
        global_shape: (Cg, H, W) of ``env.global_map()``; required iff ``config.global_state``.
        device: where networks, optimizer and memories live.
        seed: the root seed of one run; ``seeds``: the root seeds of a run group's S runs
            instead (world axis S * E, run-major). Every network initialisation, replay
            sampling stream and exploration draw of a run derives from its seed.

    Attributes set here: ``config``, ``num_agents``, ``num_envs``, ``num_actions``, ``view_shape``,
    ``feature_size``, ``global_shape``, ``device``, ``seeds``, ``num_runs`` (S), ``centralised``,
    ``members_per_run`` (1 centralised, N distributed), ``n_nets`` (S * members_per_run),
    ``rows`` (network rows per member and world step: E distributed, E * N centralised),
    ``layout``, ``num_updates``.

    The contract, everything the training side (``training/``: teams, rollout, run, evaluation, prey) calls on a
    learner, is declared here, each either abstract or with a default that fits a learner without the thing:

    - class attributes: ``config_cls``, ``on_policy`` (updates on its own rollouts: the rollout loop asks
      :meth:`ready`), ``max_actions``, ``loss_key`` (the key of :meth:`update`'s per-member loss);
    - building: :meth:`needs_global_map`, :meth:`play_config` (classmethods);
    - playing: :meth:`act`, :meth:`observe` (one :class:`~pursuit_marl.learners.transition.Transition`),
      :meth:`break_streams` (worlds reset outside the step loop), :meth:`reset_hidden` (a frozen learner's
      acting state where worlds reset);
    - learning: :meth:`ready`, :meth:`update`, :meth:`mark_demonstrations` (which worlds a teacher plays);
    - checkpoints: :meth:`state_dict`, :meth:`load_state_dict`, :meth:`load_online_tensors` (trained prey),
      and the incremental replay of :meth:`replay_positions`, :meth:`replay_changes`,
      :meth:`load_replay_changes`, :meth:`replay_slots`;
    - attributes: ``config``, ``num_runs``, ``members_per_run``, ``num_updates``.
    """

    def __init_subclass__(cls, **kwargs) -> None:
        # a learner's observe takes one Transition; users' code written for the old ten-argument form keeps working
        super().__init_subclass__(**kwargs)
        if "observe" in cls.__dict__:
            cls.observe = _taking_old_arguments(cls.__dict__["observe"])


    config_cls: ClassVar[type[LearnerConfig]] = LearnerConfig
    on_policy: ClassVar[bool] = False
    max_actions: ClassVar[int | None] = None  # the largest action count the learner's storage can hold
    #: the key of :meth:`update`'s output that holds each member's loss (n_nets,): the loss a run logs
    loss_key: ClassVar[str] = "loss"

    def __init__(self, config: LearnerConfig, *, num_agents: int, num_envs: int, view_shape: Sequence[int],
                 feature_size: int, num_actions: int, global_shape: Sequence[int] | None = None,
                 device: torch.device | str = "cpu", seed: int = 0, seeds: Sequence[int] | None = None) -> None:
        name = type(self).__name__
        cls = self.config_cls
        if not isinstance(config, cls):
            article = "an" if cls.__name__[0] in "AEIOU" else "a"
            raise TypeError(f"config must be {article} {cls.__name__}, got {type(config).__name__}")
        for arg, v, lo in (("num_agents", num_agents, 1), ("num_envs", num_envs, 1), ("num_actions", num_actions, 2)):
            if not is_int(v) or v < lo:
                raise ConfigError(f"{name}.{arg}={v!r} is invalid: allowed is an integer >= {lo}.")
        if self.max_actions is not None and num_actions > self.max_actions:
            raise ConfigError(f"{name}.num_actions={num_actions} is invalid: replay stores actions as uint8, "
                              f"allowed is <= {self.max_actions}.")
        if self.needs_global_map(config) != (global_shape is not None):
            raise ConfigError(
                f"{name}.global_shape={global_shape!r} is invalid with {cls.__name__}.global_state="
                f"{config.global_state}: pass the env.global_map() shape (Cg, H, W) exactly when the learner uses the "
                f"global map ({name}.needs_global_map(config) is {self.needs_global_map(config)})."
            )
        seeds = (seed,) if seeds is None else tuple(seeds)
        if not seeds or not all(is_int(s) and s >= 0 for s in seeds) or len(set(seeds)) != len(seeds):
            raise ConfigError(f"{name}.seeds={seeds!r} is invalid: give one or more distinct integers >= 0.")
        self.config = config
        self.num_agents, self.num_envs, self.num_actions = num_agents, num_envs, num_actions
        self.view_shape = tuple(int(v) for v in view_shape)
        self.feature_size = int(feature_size)
        self.global_shape = None if global_shape is None else tuple(int(v) for v in global_shape)
        self.device = torch.device(device)
        self.seeds, self.num_runs = seeds, len(seeds)
        self.seed = seeds[0]
        self.centralised = config.mode == "centralised"
        self.members_per_run = 1 if self.centralised else num_agents
        self.n_nets = self.num_runs * self.members_per_run
        self.rows = num_envs * num_agents if self.centralised else num_envs
        # the agents' networks see the global map only with config.global_state (a mixer or a centralised
        # critic may use it where the agents act on their own views)
        self.input_global_shape = self.global_shape if config.global_state else None
        self.layout = AgentLayout(self.num_runs, num_agents, self.centralised, self.view_shape, self.feature_size,
                                  self.input_global_shape, self.device)
        # exploration / policy-sampling draws of each run: stream (seed, 2)
        self.act_draws = DrawStream(stream_keys(seeds, 2, device=self.device), salt=5)
        self.num_updates = 0

    # ------------------------------------------------------------------ global map
    @classmethod
    def needs_global_map(cls, config: LearnerConfig) -> bool:
        """Whether a learner of this class with ``config`` needs ``env.global_map()`` (to act or to learn):
        by default exactly when its networks take it as input (``config.global_state``). A mixer or a
        centralised critic needs it (in :meth:`observe`, to learn) while the agents act on their own views."""
        return bool(config.global_state)

    @classmethod
    def play_config(cls, config: LearnerConfig, num_envs: int) -> LearnerConfig:
        """``config`` for a learner that only plays (evaluation, rendering: it never learns) ``num_envs`` worlds
        per run: with the smallest replay memory that holds them; by default ``config`` itself (no memory)."""
        return config

    # ------------------------------------------------------------------ the contract: playing and learning
    def act(self, view: torch.Tensor, features: torch.Tensor, epsilon: float | torch.Tensor,
            global_map: torch.Tensor | None = None) -> torch.Tensor:  # pragma: no cover
        """Actions (S * E, N) int64 for the env's observations, view (S * E, N, C, h, w) and features
        (S * E, N, F), and ``global_map`` (S * E, Cg, H, W) where the networks take it (``config.global_state``).
        ``epsilon`` (a float or a tensor broadcastable to (S * E, N)): the exploration; 0 plays greedily.
        Each call is one draw of every run's acting stream, whatever epsilon is."""
        raise NotImplementedError

    def observe(self, step: Transition) -> None:  # pragma: no cover
        """Take one env step of every world and agent (a :class:`~pursuit_marl.learners.transition.Transition`
        in the env's layout), to learn from it: stored in replay, or appended to the rollout. The global maps
        are given exactly when :meth:`needs_global_map` says so."""
        raise NotImplementedError

    def ready(self) -> bool:
        """Whether the next :meth:`update` has what it needs from playing: an on-policy learner's full rollout.
        By default True (a replay learner updates when the run's schedule says, ``training/rollout.py``)."""
        return True

    def update(self) -> dict[str, torch.Tensor]:  # pragma: no cover
        """One update of every member; detached tensors, among them ``out[loss_key]``, each member's loss
        (n_nets,)."""
        raise NotImplementedError

    def break_streams(self) -> None:
        """The worlds were reset outside the step loop (a new game of the rollout loop): the next :meth:`observe`
        starts new episodes. By default nothing to do (a learner that keeps no streams)."""

    def mark_demonstrations(self, worlds: torch.Tensor) -> None:
        """Which worlds (S * E,) bool a scripted teacher plays (config.teacher), their transitions the teacher's
        moves. By default nothing to do: only a learner that learns from demonstrations (DQN's demo_margin)
        treats them apart."""

    def reset_hidden(self, done: torch.Tensor | None = None) -> None:
        """Zero the acting state of the worlds where ``done`` (S * E,) is True (None: of every world), as a
        frozen team does where its worlds reset. By default nothing to do: only a recurrent learner (DRQN) acts
        from a state of its own."""

    def _check_worlds(self, view: torch.Tensor, features: torch.Tensor) -> int:
        """The number of worlds (S * E) of env observations, checked against the S * E the learner was built for."""
        e = self.layout.check_obs(view, features)
        if e != self.num_envs * self.num_runs:
            raise ValueError(f"the learner was built for num_envs={self.num_envs} x {self.num_runs} run(s), "
                             f"got observations of {e} worlds")
        return e

    # ------------------------------------------------------------------ building
    def build_ensemble(self, make: Callable[[int, torch.Generator], nn.Module], members_per_run: int | None = None,
                       key: int = 0) -> nn.Module:
        """One network of S x ``members_per_run`` members (default: the learner's, n_nets in all) from
        ``make(members, generator)``, which builds a network of that many members initialised from the
        generator. Run r's members are initialised from ``make_generator(seeds[r], key)`` exactly as a
        run alone initialises its network (key 0: the agents' networks; other networks, such as a mixer
        with one member per run, take keys of their own)."""
        per_run = self.members_per_run if members_per_run is None else members_per_run
        nets = [make(per_run, make_generator(s, key)) for s in self.seeds]
        if len(nets) == 1:
            return nets[0].to(self.device)
        whole = make(self.num_runs * per_run, torch.Generator().manual_seed(0))  # shapes only: overwritten below
        with torch.no_grad():
            for name, p in whole.named_parameters():
                parts = [dict(n.named_parameters())[name] for n in nets]
                p.copy_(torch.cat(parts))
        return whole.to(self.device)

    def make_optimizer(self, *nets: nn.Module) -> MemberAdam:
        """One Adam over the ensembles ``nets`` (element-wise, so one independent Adam per member),
        stepping each run's members as tensors of their own (:mod:`~pursuit_marl.learners.optim`).
        Every parameter's leading axis holds S runs' members (n_nets, or S for one member per run)."""
        self.params = [p for net in nets for p in net.parameters()]
        for p in self.params:
            if p.shape[0] % self.num_runs:
                raise AssertionError(f"parameter of shape {tuple(p.shape)} has no member axis of {self.num_runs} runs")
        return MemberAdam(self.params, self.num_runs, lr=self.config.lr, eps=self.config.adam_eps, device=self.device)

    # ------------------------------------------------------------------ acting helpers
    def explore_draws(self, worlds: int) -> tuple[torch.Tensor, torch.Tensor]:
        """(S * E, N) uniforms in [0, 1) and (S * E, N) uniform random actions: one draw of each run's
        acting stream (each run draws the same numbers alone or in a group)."""
        n = worlds // self.num_runs * self.num_agents
        keys = self.act_draws.keys(2 * n)  # (S, 2n)
        u = (keys[:, :n] >> 8).to(torch.float32) * (1.0 / (1 << 24))
        a = DrawStream.below(keys[:, n:], self.num_actions)
        return u.reshape(worlds, self.num_agents), a.reshape(worlds, self.num_agents)

    def epsilon_greedy(self, q_greedy: Callable[[], torch.Tensor], worlds: int,
                       epsilon: float | torch.Tensor) -> torch.Tensor:
        """Epsilon-greedy actions (S * E, N): random where this step's uniform < epsilon, else
        ``q_greedy()``'s. The draws are made whatever epsilon is (so a run's stream does not depend
        on the schedule); ``q_greedy`` is not called when epsilon >= 1."""
        u, random_actions = self.explore_draws(worlds)
        if isinstance(epsilon, (int, float)) and epsilon >= 1:
            return random_actions
        explore = u < torch.as_tensor(epsilon, device=self.device)
        return torch.where(explore, random_actions, q_greedy())

    # ------------------------------------------------------------------ learning helpers
    def learned_rewards(self, rewards: torch.Tensor) -> torch.Tensor:
        """The rewards (E, N) the agents learn from, given the env's (E, N): each agent's own, or with
        ``config.team_reward`` its team's sum for every agent (the one place the choice is applied)."""
        if self.config.team_reward:
            return rewards.sum(dim=1, keepdim=True).expand_as(rewards)
        return rewards

    def gradient_step(self, per_network_loss: torch.Tensor, clip_groups: int | None = None) -> dict[str, torch.Tensor]:
        """One optimizer step of every member from its own loss (``per_network_loss``, (n_nets,), or (S,)
        for losses of whole runs).

        The losses are summed before backward, so that each member gets exactly its own loss's
        gradient; with ``config.grad_clip`` the gradient is clipped in ``clip_groups`` groups (default
        n_nets: each member on its own; S: each run's parameters together, for a joint loss). Counts
        the update in ``num_updates``. Returns ``{"grad_norm": (clip_groups,)}`` (before clipping) when
        clipping, else ``{}``.
        """
        self.optimizer.zero_grad(set_to_none=True)
        per_network_loss.sum().backward()
        out = {}
        if self.config.grad_clip is not None:
            out = self.clip_gradients(self.n_nets if clip_groups is None else clip_groups)
        self.optimizer.step()
        self.num_updates += 1
        return out

    def clip_gradients(self, groups: int) -> dict[str, torch.Tensor]:
        """Clip the gradient of all ``params`` to ``config.grad_clip`` in ``groups`` groups (as one network
        per group); ``{"grad_norm": (groups,)}``, the norms before clipping."""
        return {"grad_norm": clip_grad_norm_per_member_(self.params, groups, self.config.grad_clip)}

    def per_run(self, x: torch.Tensor) -> torch.Tensor:
        """A per-member tensor (n_nets, ...) as (S, members_per_run, ...)."""
        return x.reshape(self.num_runs, self.members_per_run, *x.shape[1:])

    # ------------------------------------------------------------------ state of one run
    def members(self, run: int) -> slice:
        """The member indices of run ``run`` (0 <= run < S)."""
        if not 0 <= run < self.num_runs:
            raise IndexError(f"run {run} out of range 0..{self.num_runs - 1}")
        return slice(run * self.members_per_run, (run + 1) * self.members_per_run)

    def run_block(self, x: torch.Tensor, run: int) -> torch.Tensor:
        """Run ``run``'s block of a tensor whose leading axis holds S runs' members (a view)."""
        self.members(run)  # range check
        per = x.shape[0] // self.num_runs
        return x[run * per:(run + 1) * per]

    def network_tensors(self, prefix: str, net: nn.Module, run: int = 0) -> dict[str, torch.Tensor]:
        """Run ``run``'s members of ``net`` as ``{prefix.<name>: tensor}`` (what a run alone saves)."""
        return {f"{prefix}.{k}": self.run_block(v.detach(), run).clone() for k, v in net.state_dict().items()}

    def load_network_tensors(self, prefix: str, net: nn.Module, learner_state: dict[str, torch.Tensor],
                             run: int = 0) -> None:
        own = net.state_dict()
        sub = {k[len(prefix) + 1:]: v for k, v in learner_state.items() if k.startswith(prefix + ".")}
        if set(sub) != set(own):
            raise ValueError(f"{prefix} parameters do not match: missing {sorted(set(own) - set(sub))}, "
                             f"unexpected {sorted(set(sub) - set(own))}")
        with torch.no_grad():
            for k, v in sub.items():
                dst = self.run_block(own[k], run)
                if tuple(v.shape) != tuple(dst.shape):
                    raise ValueError(f"{prefix}.{k} has shape {tuple(v.shape)}, expected {tuple(dst.shape)}")
                dst.copy_(v)

    def optimizer_tensors(self, net: nn.Module, run: int = 0, prefix: str = "optim") -> dict[str, torch.Tensor]:
        """Run ``run``'s Adam moments of ``net``'s parameters as ``<prefix>.<param name>.<step|exp_avg|exp_avg_sq>``
        (after a first step)."""
        out = {}
        for name, p in net.named_parameters():
            for k, v in self.optimizer.state.get(p, {}).items():
                out[f"{prefix}.{name}.{k}"] = (v[run] if k == "step" else self.run_block(v, run)).detach().clone()
        return out

    def load_optimizer_tensors(self, net: nn.Module, learner_state: dict[str, torch.Tensor], run: int = 0,
                               prefix: str = "optim") -> None:
        for name, p in net.named_parameters():
            entry = {k: learner_state[f"{prefix}.{name}.{k}"] for k in ADAM_STATE
                     if f"{prefix}.{name}.{k}" in learner_state}
            if not entry:
                continue
            own = self.optimizer._state(p)
            for k, v in entry.items():
                if k == "step":  # one count per run
                    own[k][run] = v.to(own[k])
                else:
                    self.run_block(own[k], run).copy_(v.to(p.device))

    def metadata(self, run: int = 0) -> dict[str, Any]:
        """JSON-able description of run ``run``'s learner (config, shapes, counters)."""
        return {
            "config": self.config.to_dict(), "algorithm": self.config.algorithm,
            "num_agents": self.num_agents, "num_envs": self.num_envs, "view_shape": list(self.view_shape),
            "feature_size": self.feature_size, "num_actions": self.num_actions,
            "global_shape": None if self.global_shape is None else list(self.global_shape),
            "seed": self.seeds[run], "num_updates": self.num_updates, "n_nets": self.members_per_run,
        }

    def _counter_tensors(self, run: int) -> dict[str, torch.Tensor]:
        return {"counters.num_updates": torch.tensor(self.num_updates, dtype=torch.int64),
                "counters.act_draws": torch.tensor(self.act_draws.counter, dtype=torch.int64),
                "counters.act_key": self.act_draws.key[run].clone()}

    def _load_counters(self, learner_state: dict[str, torch.Tensor], run: int) -> None:
        self.num_updates = int(learner_state["counters.num_updates"])
        self.act_draws.counter = int(learner_state["counters.act_draws"])
        self.act_draws.key[run] = learner_state["counters.act_key"].to(self.act_draws.key.device)

    # what a checkpoint writes incrementally: the replay memory (learners without one have nothing)
    def replay_positions(self, run: int = 0) -> torch.Tensor | None:
        """Where run ``run``'s replay streams are (the mark of :meth:`replay_changes`); None without a memory."""
        return None

    def replay_changes(self, run: int = 0, since: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """Run ``run``'s replay contents written since its streams were at ``since`` (None: all)."""
        return {}

    def load_replay_changes(self, learner_state: dict[str, torch.Tensor], run: int = 0) -> None:
        """Apply :meth:`replay_changes` (oldest first) to run ``run``'s memory."""

    def replay_slots(self) -> int:
        """Slots of one run's replay streams together (what a full copy of its memory holds per memory); 0
        without a memory."""
        return 0

    def load_online_tensors(self, online: dict[str, torch.Tensor], run: int = 0) -> None:
        """Load a trained network's ``online.*`` tensors (trained prey's, ``training/prey.py``) into run ``run``'s
        acting network (and its target, as a copy): to play, not to go on learning. A ValueError for a learner
        without an online network (by default)."""
        raise ValueError(f"{type(self).__name__} has no online network to load trained weights into")

    # the subclasses' checkpoint round trip
    def state_dict(self, run: int = 0, include_replay: bool = False) -> dict[str, torch.Tensor]:  # pragma: no cover
        raise NotImplementedError

    def load_state_dict(self, learner_state: dict[str, torch.Tensor], run: int = 0) -> None:  # pragma: no cover
        raise NotImplementedError


class ReplayQLearner(EnsembleLearner):
    """A replay-based Q learner (DQN family, DRQN): ``online`` and ``target`` ensembles, ``memory``.

    Subclasses build ``online`` (then call :meth:`_init_target_and_optimizer`) and ``memory``; ``memory_layout``
    (default: ``layout``) says how :meth:`observe` lays a step out for the memory. Their config is a
    :class:`~pursuit_marl.learners.dqn.QLearningConfig` (the Q settings, declared once).
    """

    online: nn.Module
    target: nn.Module
    memory: Any
    loss_key = "td_loss"

    def __init__(self, config: LearnerConfig, **kwargs: Any) -> None:
        super().__init__(config, **kwargs)
        self.memory_layout = self.layout

    @classmethod
    def play_config(cls, config: LearnerConfig, num_envs: int) -> LearnerConfig:
        """``config`` with the smallest replay memory: ``config.min_stream_slots`` slots per world."""
        return dataclasses.replace(config, replay_capacity=num_envs * config.min_stream_slots)

    def observe(self, step: Transition) -> None:
        """Store one env step of every world and agent in replay (``step`` in the env's layout: see
        :class:`~pursuit_marl.learners.transition.Transition`; ``final_*`` needed wherever an episode ended).
        ``step.view``/``step.features`` are read only on the first call (and after :meth:`break_streams`);
        later they equal the previous call's next observation, which is already stored."""
        self._check_worlds(step.next_view, step.next_features)
        self.memory.add(self.memory_layout.to_memory(step._replace(rewards=self.learned_rewards(step.rewards))))

    def _init_target_and_optimizer(self) -> None:
        self.target = copy.deepcopy(self.online)
        self.target.requires_grad_(False)
        self.optimizer = self.make_optimizer(self.online)

    @torch.no_grad()
    def sync_target(self) -> None:
        """Copy the online networks into the target networks."""
        for t, o in zip(self.target.parameters(), self.online.parameters()):
            t.copy_(o)

    def q_update_step(self, per_network_loss: torch.Tensor, clip_groups: int | None = None) -> dict[str, torch.Tensor]:
        """:meth:`gradient_step`, then the target sync every ``config.target_update`` updates."""
        out = self.gradient_step(per_network_loss, clip_groups)
        if self.num_updates % self.config.target_update == 0:
            self.sync_target()
        return out

    def break_streams(self) -> None:
        """Call after resetting the worlds outside the step loop (see the memories' ``break_streams``)."""
        self.memory.break_streams()

    def replay_positions(self, run: int = 0) -> torch.Tensor:
        return self.memory.positions(run)

    def replay_slots(self) -> int:
        return self.memory.num_streams * self.memory.slots_per_stream

    def load_online_tensors(self, online: dict[str, torch.Tensor], run: int = 0) -> None:
        self.load_network_tensors("online", self.online, online, run)
        self.load_network_tensors("target", self.target, {"target" + k[len("online"):]: v for k, v in online.items()},
                                  run)

    def replay_changes(self, run: int = 0, since: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        return self.memory.changes(run, since)

    def load_replay_changes(self, learner_state: dict[str, torch.Tensor], run: int = 0) -> None:
        self.memory.apply_changes(learner_state, run)

    def state_dict(self, run: int = 0, include_replay: bool = False) -> dict[str, torch.Tensor]:
        """Run ``run``'s state as a flat dict of plain tensors (safetensors-ready): ``online.*``,
        ``target.*``, ``optim.<param>.<step|exp_avg|exp_avg_sq>``, ``counters.*`` (update count, the
        acting stream's key and draw count) and ``replay.sample_keys`` / ``replay.sample_draws``; with ``include_replay`` the run's whole memory under ``replay.*``
        (large: see ``memory.nbytes``). A run alone and the same run in a group give the same dict."""
        out = {**self.network_tensors("online", self.online, run), **self.network_tensors("target", self.target, run),
               **self.optimizer_tensors(self.online, run), **self._counter_tensors(run)}
        replay = self.memory.state_dict(run) if include_replay else self.memory.sampler_state(run)
        out.update({f"replay.{k}": v for k, v in replay.items()})
        return out

    def load_state_dict(self, learner_state: dict[str, torch.Tensor], run: int = 0) -> None:
        """Restore what :meth:`state_dict` returned (same config and shapes) into run ``run``."""
        self.load_network_tensors("online", self.online, learner_state, run)
        self.load_network_tensors("target", self.target, learner_state, run)
        self.load_optimizer_tensors(self.online, learner_state, run)
        self._load_counters(learner_state, run)
        replay = {k[len("replay."):]: v for k, v in learner_state.items() if k.startswith("replay.")}
        if "view_bits" in replay:
            self.memory.load_state_dict(replay, run)
        else:
            self.memory.load_sampler_state(replay, run)
