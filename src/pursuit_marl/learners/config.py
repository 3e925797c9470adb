"""What the learners' frozen config dataclasses share: the JSON round trip and the checks of common fields."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Sequence

from ..checks import is_int, is_number
from ..errors import ConfigError
from .precision import PRECISIONS

MODES = ("distributed", "centralised")
TORSOS = ("mlp", "conv")  # networks.build_torso's kinds


class JsonConfig:
    """Mixin for frozen config dataclasses: ``to_dict`` (tuples as lists) and a strict ``from_dict``."""

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]):
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(
                f"{cls.__name__} has no field(s) {', '.join(unknown)}; known fields are: {', '.join(sorted(known))}"
            )
        return cls(**data)


def validate_learner_fields(cfg: Any, cls: str, dense: Sequence[str]) -> Callable[[bool, str, str], None]:
    """Check the fields every learner config has (DQN, DRQN, A2C); returns the ``need`` checker.

    Those fields: mode, global_state, torso, hidden, conv_channels, the dense widths named in
    ``dense``, lr, adam_eps, gamma, grad_clip, precision, team_reward. Each failure raises
    ``ConfigError("<cls>.<field>=<value> is invalid: <allowed>.")``.
    """

    def need(ok: bool, name: str, allowed: str) -> None:
        if not ok:
            raise ConfigError(f"{cls}.{name}={getattr(cfg, name)!r} is invalid: {allowed}.")

    need(isinstance(cfg.global_state, bool), "global_state", "allowed is True or False")
    need(cfg.mode in MODES, "mode", f"allowed is one of {MODES}")
    need(cfg.torso in TORSOS, "torso", f"allowed is one of {TORSOS}")
    need(isinstance(cfg.hidden, tuple) and 1 <= len(cfg.hidden) <= 8
         and all(is_int(h) and 1 <= h <= 65536 for h in cfg.hidden),
         "hidden", "allowed is 1..8 layer widths, each an integer in 1..65536")
    need(isinstance(cfg.conv_channels, tuple) and 1 <= len(cfg.conv_channels) <= 4
         and all(is_int(c) and 1 <= c <= 1024 for c in cfg.conv_channels),
         "conv_channels", "allowed is 1..4 filter counts, each an integer in 1..1024")
    for name in dense:
        v = getattr(cfg, name)
        need(is_int(v) and 1 <= v <= 65536, name, "allowed is an integer in 1..65536")
    need(is_number(cfg.lr) and 0 < cfg.lr <= 1, "lr", "allowed is 0 < lr <= 1")
    need(is_number(cfg.adam_eps) and 0 < cfg.adam_eps <= 1, "adam_eps", "allowed is 0 < adam_eps <= 1")
    need(is_number(cfg.gamma) and 0 <= cfg.gamma <= 1, "gamma", "allowed is 0 <= gamma <= 1")
    need(cfg.grad_clip is None or (is_number(cfg.grad_clip) and cfg.grad_clip > 0), "grad_clip",
         "allowed is None or a number > 0")
    need(cfg.precision in PRECISIONS, "precision", f"allowed is one of {PRECISIONS}")
    need(isinstance(cfg.team_reward, bool), "team_reward", "allowed is True or False")
    return need


@dataclasses.dataclass(frozen=True)
class LearnerConfig(JsonConfig):
    """The fields every learner config has, with their defaults; frozen and validated at construction.

    Subclasses (``DQNConfig``, ``DRQNConfig``, ``A2CConfig``) add their own fields, may redeclare
    a default, and extend ``_validate``.
    """

    mode: str = "distributed"
    """'distributed' (one network, memory and update per agent) or 'centralised' (one shared by all)."""
    global_state: bool = False
    """Add the global map (E, 3, H, W) as an extra network input (meant for 'centralised' mode)."""
    torso: str = "mlp"
    """Network torso: 'mlp' (flattened view ++ features -> hidden) or 'conv' (MAgent's); see networks.build_torso."""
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
    grad_clip: float | None = None
    """Max L2 gradient norm per agent network (None: no clipping; MAgent uses 5.0), > 0."""
    precision: str = "float32"
    """Updates' matrix products: 'float32' or 'bfloat16' (mixed precision, see learners/precision.py)."""
    team_reward: bool = False
    """Learn every agent from its team's summed reward instead of its own (VDN and QMIX always do: one team value)."""

    def __post_init__(self) -> None:
        # JSON gives lists: store tuples so that the config stays hashable and comparable.
        for name in ("hidden", "conv_channels"):
            value = getattr(self, name)
            if isinstance(value, list):
                object.__setattr__(self, name, tuple(value))
        self._validate()

    def _validate(self) -> None:
        validate_learner_fields(self, type(self).__name__, dense=("conv_dense", "feature_dense", "global_dense"))

    @property
    def learns_from_demonstrations(self) -> bool:
        """Whether the learner needs a teacher's moves (DQNConfig's demo_margin); by default it does not."""
        return False



def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of a dataclass (its attribute docstring), base classes first.

    Read from the source, as tyro and Sphinx do: a string literal right after an annotated
    assignment documents that field. The CLI's help texts are these.
    """
    import ast
    import inspect
    import textwrap

    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if klass is object or not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError):  # no source (e.g. made at run time)
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for node, nxt in zip(body, body[1:]):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(nxt, ast.Expr)
                    and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str)):
                docs[node.target.id] = " ".join(nxt.value.value.split())
    return docs
