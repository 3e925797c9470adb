"""The DQN family in one implementation: DQN, double DQN, duelling DQN, duelling double DQN.

``DQNConfig.double`` chooses the target rule and ``DQNConfig.dueling`` the head;
``DQNConfig.preset(name)`` gives the four named algorithms (the paper's method is
``"dueling_dqn"``). ``DQNConfig.mode`` chooses how the predators share learning:

``"distributed"`` (the paper's method)
    every agent has its own online network, target network, Adam state, gradient
    clipping, replay memory and sampling generator. They are stored as ensembles
    with a leading agent axis N and updated in one batched step; because the loss is
    a sum of per-agent losses, members never mix and Adam is element-wise, this is
    exactly N separate learners (``tests/test_ensemble_independence.py``).
``"centralised"`` (the paper's baseline, NOTES item 8)
    one network and one replay memory shared by all predators, trained on every
    predator's transitions (the agent index is already in the features); with
    ``global_state=True`` the global map is an extra input.

TD target (NOTES items 2 and 3), per agent and sampled transition:

    DQN:    y = r + gamma * (1 - terminated) * max_a Q_target(s', a)
    double: y = r + gamma * (1 - terminated) * Q_target(s', argmax_a Q_online(s', a))

and the loss is mean_b L(Q_online(s_t, a_t) - y) with L squared error ("mse", the
paper's) or Huber (delta 1). Only ``terminated`` stops bootstrapping: a truncated
step bootstraps from its final observation.

Shapes: E worlds, N agents, A actions; the learner takes env tensors (E, N, ...).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, Sequence

import torch
import torch.nn.functional as F

from ..errors import ConfigError
from ._config import MODES, JsonConfig, _is_int, validate_learner_fields
from ._precision import forward_precision
from ._seeding import derive_seed, make_generator
from .ensemble import clip_grad_norm_per_member_
from .networks import DUELING_AGGS, QNetwork
from .replay import ReplayBatch, ReplayMemory

__all__ = ["DQNConfig", "DQNLearner", "td_targets", "DQN_PRESETS", "MODES", "LOSSES"]

_ADAM_STATE = ("step", "exp_avg", "exp_avg_sq", "max_exp_avg_sq")
LOSSES = ("mse", "huber")

#: The four algorithms of the family, as overrides of the DQNConfig defaults.
DQN_PRESETS: dict[str, dict[str, Any]] = {
    "dueling_dqn": {"dueling": True, "double": False},  # the paper's method
    "dqn": {"dueling": False, "double": False},
    "double_dqn": {"dueling": False, "double": True},
    "dueling_double_dqn": {"dueling": True, "double": True},  # MAgent's DeepQNetwork default
}


def validate_q_learning_fields(cfg: Any, cls: str, dense: Sequence[str]):
    """Check the fields every Q-learning config shares (DQN, DRQN); returns the ``need`` checker.

    Each failure raises ``ConfigError("<cls>.<field>=<value> is invalid: <allowed>.")``.
    """
    need = validate_learner_fields(cfg, cls, dense)
    for name in ("double", "dueling"):
        need(isinstance(getattr(cfg, name), bool), name, "allowed is True or False")
    need(cfg.dueling_agg in DUELING_AGGS, "dueling_agg", f"allowed is one of {DUELING_AGGS}")
    need(cfg.loss in LOSSES, "loss", f"allowed is one of {LOSSES}")
    need(_is_int(cfg.batch_size) and 1 <= cfg.batch_size <= 2**20, "batch_size", "allowed is an integer in 1..2**20")
    need(_is_int(cfg.target_update) and cfg.target_update >= 1, "target_update", "allowed is an integer >= 1")
    return need


@dataclass(frozen=True)
class DQNConfig(JsonConfig):
    """Hyper-parameters of the DQN family, with the paper's defaults (Table 2).

    Frozen and validated at construction; ``DQNConfig.preset(name, **overrides)``
    for the named algorithms, ``to_dict``/``from_dict`` for JSON.
    """

    double: bool = False
    """Double DQN target: the online network picks argmax_a Q(s', a), the target network scores it."""
    dueling: bool = True
    """Duelling head Q = V + A - agg(A) (True) or a plain linear Q head (False)."""
    dueling_agg: str = "mean"
    """Duelling aggregation: 'mean' (paper eq. 10) or 'max' (eq. 8)."""
    mode: str = "distributed"
    """'distributed' (one network, memory and update per agent) or 'centralised' (one shared by all)."""
    global_state: bool = False
    """Add the global map (E, 3, H, W) as an extra network input (meant for 'centralised' mode)."""
    torso: str = "mlp"
    """Network torso: 'mlp' (flattened view ++ features -> hidden) or 'conv' (MAgent's)."""
    hidden: tuple[int, ...] = (256, 256)
    """'mlp' torso layer widths, 1..8 layers each 1..65536."""
    conv_channels: tuple[int, ...] = (32, 32)
    """'conv' torso: filters of each 3x3 convolution, 1..4 layers each 1..1024."""
    conv_dense: int = 256
    """'conv' torso: width of the dense layer on the convolution output, 1..65536."""
    feature_dense: int = 256
    """'conv' torso: width of the dense layer on the feature vector, 1..65536."""
    global_dense: int = 256
    """Width of the dense layer on the global map (global_state=True), 1..65536."""
    lr: float = 1e-4
    """Adam learning rate, in (0, 1]."""
    adam_eps: float = 1e-8
    """Adam epsilon, in (0, 1]."""
    gamma: float = 0.99
    """Discount factor, in [0, 1]."""
    batch_size: int = 512
    """Transitions per agent per update (centralised: per update), 1..2**20."""
    target_update: int = 1000
    """Updates between hard copies of the online network into the target network, >= 1."""
    grad_clip: float | None = None
    """Max L2 gradient norm per agent network (None: no clipping; MAgent uses 5.0), > 0."""
    loss: str = "mse"
    """TD loss: 'mse' (squared error, the paper's) or 'huber' (delta 1)."""
    replay_capacity: int = 2**20
    """Slots per replay memory (one memory per agent, or the shared one), >= 3 * streams."""
    precision: str = "float32"
    """Updates' matrix products: 'float32' or 'bfloat16' (mixed precision, see learners/_precision.py)."""

    def __post_init__(self) -> None:
        # JSON gives lists: store tuples so that the config stays hashable and comparable.
        for name in ("hidden", "conv_channels"):
            value = getattr(self, name)
            if isinstance(value, list):
                object.__setattr__(self, name, tuple(value))
        self._validate()

    def _validate(self) -> None:
        need = validate_q_learning_fields(self, "DQNConfig", dense=("conv_dense", "feature_dense", "global_dense"))
        need(_is_int(self.replay_capacity) and self.replay_capacity >= 3, "replay_capacity",
             "allowed is an integer >= 3 (and >= 3 slots per stream)")

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> "DQNConfig":
        """One of ``DQN_PRESETS`` ('dueling_dqn', 'dqn', 'double_dqn', 'dueling_double_dqn'), with overrides."""
        if name not in DQN_PRESETS:
            raise ConfigError(f"unknown DQN preset {name!r}; choose one of: {', '.join(DQN_PRESETS)}")
        return cls.from_dict({**DQN_PRESETS[name], **overrides})

    @property
    def algorithm(self) -> str:
        """The preset name this config's (dueling, double) flags correspond to."""
        for name, flags in DQN_PRESETS.items():
            if flags == {"dueling": self.dueling, "double": self.double}:
                return name
        raise AssertionError("unreachable")



def td_targets(reward: torch.Tensor, terminated: torch.Tensor, next_q_target: torch.Tensor, gamma: float,
               next_q_online: torch.Tensor | None = None) -> torch.Tensor:
    """TD targets y (..., ) from rewards (...), terminated flags (...) and next-state Q values (..., A).

    ``next_q_online`` None: DQN, y = r + gamma (1 - term) max_a Q_target(s', a).
    Given: double DQN, y = r + gamma (1 - term) Q_target(s', argmax_a Q_online(s', a)).
    """
    if next_q_online is None:
        best = next_q_target.amax(dim=-1)
    else:
        choice = next_q_online.argmax(dim=-1, keepdim=True)
        best = next_q_target.gather(-1, choice).squeeze(-1)
    return reward + gamma * (~terminated.bool()).to(best.dtype) * best


class DQNLearner:
    """Epsilon-greedy acting, replay and updates for N predators (see the module docstring).

    Args:
        config: a :class:`DQNConfig`.
        num_agents: N >= 1 predators acting in each world.
        num_envs: E >= 1 worlds stepped together (fixes the replay streams).
        view_shape: (C, h, w) of one agent's view (env: ``(4, cfg.predator_window, cfg.predator_window)``).
        feature_size: F (env: ``cfg.feature_size("predator")``).
        num_actions: A, 2..256 (env: 17 for predators).
        global_shape: (Cg, H, W) of ``env.state()``; required iff ``config.global_state``.
        device: where networks, optimizer and replay live.
        seed: root seed; network initialisation, replay sampling and the default action
            generator are derived from it.

    Attributes: ``online``, ``target`` (:class:`QNetwork`, ``n_nets`` members: N distributed,
    1 centralised), ``optimizer`` (one Adam over the ensemble, element-wise, so N
    independent Adams), ``memory`` (:class:`ReplayMemory`), ``num_updates``,
    ``act_generator``.
    """

    def __init__(self, config: DQNConfig, *, num_agents: int, num_envs: int, view_shape: Sequence[int],
                 feature_size: int, num_actions: int, global_shape: Sequence[int] | None = None,
                 device: torch.device | str = "cpu", seed: int = 0) -> None:
        if not isinstance(config, DQNConfig):
            raise TypeError(f"config must be a DQNConfig, got {type(config).__name__}")
        for name, v, lo in (("num_agents", num_agents, 1), ("num_envs", num_envs, 1), ("num_actions", num_actions, 2)):
            if not isinstance(v, int) or isinstance(v, bool) or v < lo:
                raise ConfigError(f"DQNLearner.{name}={v!r} is invalid: allowed is an integer >= {lo}.")
        if num_actions > 256:
            raise ConfigError(f"DQNLearner.num_actions={num_actions} is invalid: replay stores actions as uint8, allowed is <= 256.")
        if config.global_state != (global_shape is not None):
            raise ConfigError(
                f"DQNLearner.global_shape={global_shape!r} is invalid with DQNConfig.global_state={config.global_state}: "
                "pass the env.state() shape (Cg, H, W) exactly when global_state is True."
            )
        self.config = config
        self.num_agents, self.num_envs, self.num_actions = num_agents, num_envs, num_actions
        self.view_shape = tuple(int(v) for v in view_shape)
        self.feature_size = int(feature_size)
        self.global_shape = None if global_shape is None else tuple(int(v) for v in global_shape)
        self.device = torch.device(device)
        self.seed = seed
        self.centralised = config.mode == "centralised"
        self.n_nets = 1 if self.centralised else num_agents
        streams = num_envs * num_agents if self.centralised else num_envs
        if config.replay_capacity < 3 * streams:
            raise ConfigError(
                f"DQNConfig.replay_capacity={config.replay_capacity} is invalid for {streams} replay streams: "
                f"allowed is >= {3 * streams} (3 slots per stream)."
            )

        init_gen = make_generator(seed, 0)  # CPU generator: parameters are initialised on CPU, then moved
        self.online = QNetwork(
            self.n_nets, self.view_shape, self.feature_size, num_actions, torso=config.torso, hidden=config.hidden,
            conv_channels=config.conv_channels, conv_dense=config.conv_dense, feature_dense=config.feature_dense,
            dueling=config.dueling, dueling_agg=config.dueling_agg, global_shape=self.global_shape,
            global_dense=config.global_dense, generator=init_gen,
        ).to(self.device)
        self.target = copy.deepcopy(self.online)
        self.target.requires_grad_(False)
        self.params = list(self.online.parameters())
        self.optimizer = torch.optim.Adam(self.params, lr=config.lr, eps=config.adam_eps, **self._adam_impl())
        self.memory = ReplayMemory(
            self.n_nets, streams, config.replay_capacity, view_shape=self.view_shape, feature_size=self.feature_size,
            global_shape=self.global_shape, device=self.device, seed=derive_seed(seed, 1),
        )
        self.act_generator = make_generator(seed, 2, device=self.device)
        self.num_updates = 0

    def _adam_impl(self) -> dict[str, bool]:
        # The fused kernel (CPU and CUDA) was the fastest measured; fall back to foreach elsewhere.
        if self.device.type in ("cpu", "cuda"):
            return {"fused": True}
        return {"foreach": True}

    # ------------------------------------------------------------------ layout between env and networks
    def _to_nets(self, x: torch.Tensor) -> torch.Tensor:
        """(E, N, ...) -> (n_nets, rows, ...): (N, E, ...) distributed, (1, E*N, ...) centralised."""
        x = x.to(self.device)
        if self.centralised:
            return x.reshape(1, x.shape[0] * x.shape[1], *x.shape[2:])
        return x.transpose(0, 1)

    def _from_nets(self, y: torch.Tensor, e: int) -> torch.Tensor:
        """Inverse of :meth:`_to_nets` for outputs (n_nets, rows, ...)."""
        if self.centralised:
            return y.reshape(e, self.num_agents, *y.shape[2:])
        return y.transpose(0, 1)

    def _global_to_nets(self, g: torch.Tensor | None, e: int) -> torch.Tensor | None:
        """(E, Cg, H, W) -> the network layout of :meth:`_to_nets`, repeated for every agent."""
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

    def _global_to_memory(self, g: torch.Tensor | None) -> torch.Tensor | None:
        """(E, Cg, H, W) -> (S, Cg, H, W) memory streams."""
        if g is None or self.global_shape is None:
            return g
        g = g.to(self.device)
        if self.centralised:
            return g.repeat_interleave(self.num_agents, dim=0)
        return g

    def _check_env_obs(self, view: torch.Tensor, feat: torch.Tensor) -> int:
        e, n = view.shape[:2]
        if tuple(view.shape) != (e, self.num_agents, *self.view_shape) or tuple(feat.shape) != (e, self.num_agents, self.feature_size):
            raise ValueError(
                f"expected view (E, N={self.num_agents}, {self.view_shape}) and features (E, N, {self.feature_size}), "
                f"got {tuple(view.shape)} and {tuple(feat.shape)}"
            )
        return e

    # ------------------------------------------------------------------ acting
    @torch.inference_mode()
    def q_values(self, view: torch.Tensor, features: torch.Tensor, global_state: torch.Tensor | None = None) -> torch.Tensor:
        """Online Q values (E, N, A) for env observations view (E, N, C, h, w), features (E, N, F)."""
        e = self._check_env_obs(view, features)
        q = self.online(self._to_nets(view), self._to_nets(features), self._global_to_nets(global_state, e))
        return self._from_nets(q, e)

    @torch.inference_mode()
    def act(self, view: torch.Tensor, features: torch.Tensor, epsilon: float | torch.Tensor,
            generator: torch.Generator | None = None, global_state: torch.Tensor | None = None) -> torch.Tensor:
        """Epsilon-greedy actions (E, N) int64 for all worlds and agents at once.

        ``epsilon``: a float in [0, 1] or a tensor broadcastable to (E, N) (e.g. (N,) per agent).
        ``generator``: source of the exploration draws (default ``act_generator``); per call it
        draws, in this order, E*N uniforms and E*N random actions, whatever epsilon is, so a
        run's random stream does not depend on the schedule. Greedy ties go to the lowest action.
        """
        e = self._check_env_obs(view, features)
        g = self.act_generator if generator is None else generator
        shape = (e, self.num_agents)
        explore = torch.rand(shape, generator=g, device=g.device).to(self.device) < torch.as_tensor(epsilon, device=self.device)
        random_actions = torch.randint(0, self.num_actions, shape, generator=g, device=g.device).to(self.device)
        if isinstance(epsilon, (int, float)) and epsilon >= 1:
            return random_actions
        q = self.online(self._to_nets(view), self._to_nets(features), self._global_to_nets(global_state, e))
        greedy = self._from_nets(q.argmax(dim=-1), e)
        return torch.where(explore, random_actions, greedy)

    # ------------------------------------------------------------------ replay
    def observe(self, view: torch.Tensor, features: torch.Tensor, actions: torch.Tensor, rewards: torch.Tensor,
                terminated: torch.Tensor, truncated: torch.Tensor, next_view: torch.Tensor, next_features: torch.Tensor,
                final_view: torch.Tensor | None = None, final_features: torch.Tensor | None = None, *,
                global_state: torch.Tensor | None = None, next_global_state: torch.Tensor | None = None,
                final_global_state: torch.Tensor | None = None) -> None:
        """Store one env step of every world and agent in replay.

        Args (env layout): view (E, N, C, h, w) and features (E, N, F) the actions were taken in;
        actions (E, N); rewards (E, N); terminated (E,), truncated (E,); next_view / next_features:
        ``res.obs`` (after auto-reset); final_view / final_features: ``res.info.final_obs``
        (needed whenever an episode ended). With ``global_state=True``: ``env.state()`` before the
        step, after it, and the final state before auto-reset (the env does not keep that one:
        passing the state after the step instead makes a truncated transition bootstrap from the
        new episode's first global state, with its own final view and features).
        ``view``/``features`` are read only on the first call (and after :meth:`break_streams`);
        later they equal the previous call's next observation, which is already stored.
        """
        e = self._check_env_obs(next_view, next_features)
        if e != self.num_envs:
            raise ValueError(f"the learner was built for num_envs={self.num_envs}, got observations of {e} worlds")
        term, trunc = terminated.to(self.device).bool(), truncated.to(self.device).bool()
        if self.centralised:
            term, trunc = term.repeat_interleave(self.num_agents), trunc.repeat_interleave(self.num_agents)
        opt = (lambda x: None if x is None else self._to_nets(x))
        self.memory.add(
            self._to_nets(view), self._to_nets(features), self._to_nets(actions), self._to_nets(rewards), term, trunc,
            self._to_nets(next_view), self._to_nets(next_features), opt(final_view), opt(final_features),
            global_state=self._global_to_memory(global_state), next_global_state=self._global_to_memory(next_global_state),
            final_global_state=self._global_to_memory(final_global_state),
        )

    def break_streams(self) -> None:
        """Call after resetting the worlds outside the step loop (see :meth:`ReplayMemory.break_streams`)."""
        self.memory.break_streams()

    # ------------------------------------------------------------------ learning
    def loss(self, batch: ReplayBatch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per-network TD losses (n_nets,), Q(s_t, a_t) (n_nets, B) and targets y (n_nets, B) for a batch."""
        cfg = self.config
        with forward_precision(cfg.precision, self.device):
            q = self.online(batch.view, batch.features, batch.global_state)
            with torch.no_grad():
                q_next_t = self.target(batch.next_view, batch.next_features, batch.next_global_state)
                q_next_o = self.online(batch.next_view, batch.next_features, batch.next_global_state) if cfg.double else None
        q_sa = q.float().gather(-1, batch.action.unsqueeze(-1)).squeeze(-1)
        with torch.no_grad():
            y = td_targets(batch.reward, batch.terminated, q_next_t.float(), cfg.gamma,
                           None if q_next_o is None else q_next_o.float())
        if cfg.loss == "mse":
            per = F.mse_loss(q_sa, y, reduction="none")
        else:
            per = F.huber_loss(q_sa, y, reduction="none", delta=1.0)
        return per.mean(dim=1), q_sa, y

    def update(self, batch: ReplayBatch | None = None) -> dict[str, torch.Tensor]:
        """One gradient step of every network on its own batch (sampled from replay if not given).

        Returns detached tensors of shape (n_nets,): ``td_loss``, ``q_mean`` (mean Q(s_t, a_t)),
        ``target_mean`` (mean y) and, with ``grad_clip``, ``grad_norm`` (before clipping).
        Every ``target_update`` updates the target networks are synced.
        """
        if batch is None:
            batch = self.memory.sample(self.config.batch_size)
        per, q_sa, y = self.loss(batch)
        self.optimizer.zero_grad(set_to_none=True)
        per.sum().backward()  # a sum, so that each network gets exactly its own loss's gradient
        out = {"td_loss": per.detach(), "q_mean": q_sa.detach().mean(dim=1), "target_mean": y.mean(dim=1)}
        if self.config.grad_clip is not None:
            out["grad_norm"] = clip_grad_norm_per_member_(self.params, self.n_nets, self.config.grad_clip)
        self.optimizer.step()
        self.num_updates += 1
        if self.num_updates % self.config.target_update == 0:
            self.sync_target()
        return out

    @torch.no_grad()
    def sync_target(self) -> None:
        """Copy the online networks into the target networks."""
        for t, o in zip(self.target.parameters(), self.online.parameters()):
            t.copy_(o)

    # ------------------------------------------------------------------ state
    def state_dict(self, include_replay: bool = False) -> dict[str, torch.Tensor]:
        """Everything needed to resume, as a flat dict of plain tensors (safetensors-ready).

        Keys: ``online.*``, ``target.*`` (network parameters), ``optim.<param>.<exp_avg|exp_avg_sq|step>``,
        ``counters.num_updates``, ``generator.act``, ``replay.generator.<m>``, and with
        ``include_replay`` the whole memory under ``replay.*`` (large: see ``memory.nbytes``).
        """
        out: dict[str, torch.Tensor] = {}
        for prefix, net in (("online", self.online), ("target", self.target)):
            for k, v in net.state_dict().items():
                out[f"{prefix}.{k}"] = v.detach().clone()
        names = [k for k, _ in self.online.named_parameters()]
        state = self.optimizer.state_dict()["state"]
        for i, name in enumerate(names):
            for k, v in state.get(i, {}).items():
                out[f"optim.{name}.{k}"] = v.detach().clone() if torch.is_tensor(v) else torch.tensor(v)
        out["counters.num_updates"] = torch.tensor(self.num_updates, dtype=torch.int64)
        out["generator.act"] = self.act_generator.get_state()
        replay = self.memory.state_dict()
        for k, v in replay.items():
            if include_replay or k.startswith("generator."):
                out[f"replay.{k}"] = v.clone()
        return out

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restore what :meth:`state_dict` returned (the learner must be built with the same config and shapes)."""
        for prefix, net in (("online", self.online), ("target", self.target)):
            own = net.state_dict()
            sub = {k[len(prefix) + 1:]: v for k, v in state.items() if k.startswith(prefix + ".")}
            if set(sub) != set(own):
                raise ValueError(f"{prefix} parameters do not match: missing {sorted(set(own) - set(sub))}, "
                                 f"unexpected {sorted(set(sub) - set(own))}")
            for k, v in sub.items():
                if tuple(v.shape) != tuple(own[k].shape):
                    raise ValueError(f"{prefix}.{k} has shape {tuple(v.shape)}, expected {tuple(own[k].shape)}")
            net.load_state_dict(sub)
        names = [k for k, _ in self.online.named_parameters()]
        opt_sd = self.optimizer.state_dict()
        opt_state: dict[int, dict[str, torch.Tensor]] = {}
        for i, name in enumerate(names):
            entry = {k: state[f"optim.{name}.{k}"] for k in _ADAM_STATE if f"optim.{name}.{k}" in state}
            if entry:
                opt_state[i] = entry
        opt_sd["state"] = opt_state
        self.optimizer.load_state_dict(opt_sd)
        self.num_updates = int(state["counters.num_updates"])
        self.act_generator.set_state(state["generator.act"])
        replay = {k[len("replay."):]: v for k, v in state.items() if k.startswith("replay.")}
        if "view_bits" in replay:
            self.memory.load_state_dict(replay)
        else:
            for m, g in enumerate(self.memory.generators):
                g.set_state(replay[f"generator.{m}"])

    def metadata(self) -> dict[str, Any]:
        """JSON-able description to save beside :meth:`state_dict` (config, shapes, counters)."""
        return {
            "config": self.config.to_dict(),
            "algorithm": self.config.algorithm,
            "num_agents": self.num_agents,
            "num_envs": self.num_envs,
            "view_shape": list(self.view_shape),
            "feature_size": self.feature_size,
            "num_actions": self.num_actions,
            "global_shape": None if self.global_shape is None else list(self.global_shape),
            "seed": self.seed,
            "num_updates": self.num_updates,
            "n_nets": self.n_nets,
        }
