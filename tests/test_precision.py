"""Mixed precision (``precision="bfloat16"``): the same losses and gradients as float32, to
bfloat16's tolerance, for every learner, with float32 weights and outputs; and it still learns."""

import contextlib
import warnings

import pytest
import torch

from pursuit_marl import ConfigError
from pursuit_marl.learners import precision
from pursuit_marl.learners.precision import cpu_has_native_bfloat16
from pursuit_marl.learners.a2c import A2CConfig, A2CLearner
from pursuit_marl.learners.dqn import DQNConfig, DQNLearner
from pursuit_marl.learners.drqn import DRQNConfig, DRQNLearner
from pursuit_marl.learners.transition import Transition
from pursuit_marl.training.config import TrainConfig

VIEW, FEAT, A, N, E = (4, 5, 5), 9, 6, 3, 4
SHAPES = dict(num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=3)


def fill(learner, steps: int, seed: int = 0) -> None:
    g = torch.Generator().manual_seed(seed)
    view, feat = (torch.rand(E, N, *VIEW, generator=g) < 0.3).to(torch.uint8), torch.rand(E, N, FEAT, generator=g)
    for t in range(steps):
        nv, nf = (torch.rand(E, N, *VIEW, generator=g) < 0.3).to(torch.uint8), torch.rand(E, N, FEAT, generator=g)
        if isinstance(learner, A2CLearner):
            learner.act(view, feat, 1.0)
        trunc = torch.full((E,), (t + 1) % 7 == 0)
        learner.observe(Transition(view, feat, torch.randint(0, A, (E, N), generator=g),
                                   torch.randn(E, N, generator=g), torch.zeros(E, dtype=torch.bool), trunc, nv, nf, nv, nf))
        view, feat = nv, nf


def loss_and_grads(learner, batch=None):
    if isinstance(learner, A2CLearner):
        per, _ = learner.loss()
    elif batch is not None:
        per = learner.loss(batch)[0]
    learner.optimizer.zero_grad(set_to_none=True)
    per.sum().backward()
    return per.detach(), [p.grad.detach().clone() for p in learner.params]


def make(kind: str, precision: str):
    if kind == "dqn":
        return DQNLearner(DQNConfig(hidden=(64, 64), batch_size=64, replay_capacity=512, precision=precision), **SHAPES)
    if kind == "drqn":
        return DRQNLearner(DRQNConfig(hidden=(64,), rnn_hidden=32, seq_len=4, burn_in=2, batch_size=8,
                                      replay_capacity=512, precision=precision), **SHAPES)
    return A2CLearner(A2CConfig(hidden=(64, 64), n_steps=6, precision=precision), **SHAPES)


@pytest.mark.parametrize("kind", ["dqn", "drqn", "a2c"])
def test_bfloat16_losses_and_gradients_match_float32(kind):
    full, mixed = make(kind, "float32"), make(kind, "bfloat16")
    assert all(torch.equal(a, b) for a, b in zip(full.params, mixed.params))  # one seed: the same start
    steps = 6 if kind == "a2c" else 40
    fill(full, steps)
    fill(mixed, steps)
    batch = None if kind == "a2c" else full.memory.sample(full.config.batch_size)
    loss32, g32 = loss_and_grads(full, batch)
    loss16, g16 = loss_and_grads(mixed, batch)
    assert loss16.dtype == torch.float32
    assert torch.allclose(loss16, loss32, rtol=0.05, atol=1e-3), (loss16, loss32)
    for a, b in zip(g32, g16):
        assert b.dtype == torch.float32
        for m in range(a.shape[0]):  # every member's own gradient points the same way
            cos = torch.nn.functional.cosine_similarity(a[m].flatten(), b[m].flatten(), dim=0)
            assert cos > 0.98, (kind, m, float(cos))


@pytest.mark.parametrize("kind", ["dqn", "drqn", "a2c"])
def test_bfloat16_keeps_float32_weights_and_outputs(kind):
    learner = make(kind, "bfloat16")
    fill(learner, 40 if kind != "a2c" else 6)
    learner.update()
    assert all(p.dtype == torch.float32 for p in learner.params)
    g = torch.Generator().manual_seed(5)
    view, feat = (torch.rand(E, N, *VIEW, generator=g) < 0.3).to(torch.uint8), torch.rand(E, N, FEAT, generator=g)
    actions = learner.act(view, feat, 0.0)
    assert actions.shape == (E, N) and actions.dtype == torch.int64 and int(actions.max()) < A
    if kind == "drqn":
        assert learner.hidden.dtype == torch.float32


@pytest.mark.parametrize("cls", [DQNConfig, DRQNConfig, A2CConfig])
def test_unknown_precision_is_a_clear_error(cls):
    with pytest.raises(ConfigError, match=r"precision='float16' is invalid: allowed is one of \('float32', 'bfloat16'\)"):
        cls(precision="float16")


def test_train_config_rejects_unknown_precision():
    with pytest.raises(ConfigError, match="precision"):
        TrainConfig.of(precision="fp8")


@pytest.mark.slow
def test_bfloat16_dueling_dqn_beats_random_predators_on_a_tiny_world(tmp_path):
    from helpers import assert_beats_random_predators, tiny_dqn_config
    from pursuit_marl.training.run import train

    assert_beats_random_predators(train(tiny_dqn_config(precision="bfloat16", seed=1), tmp_path / "bf16"))


@pytest.mark.parametrize("flags,expected", [
    ("fpu sse avx512f avx512_bf16", True), ("fpu amx_bf16 amx_tile", True), ("fpu sse avx2 avx512f", False)])
def test_cpu_bfloat16_units_are_read_from_cpuinfo(tmp_path, flags, expected):
    info = tmp_path / "cpuinfo"
    info.write_text(f"processor\t: 0\nmodel name\t: X\nflags\t\t: {flags}\n")
    assert cpu_has_native_bfloat16(str(info)) is expected
    assert cpu_has_native_bfloat16(str(tmp_path / "absent")) is None


@pytest.fixture(params=["autocast", "emulated"])
def arithmetic(request, monkeypatch):
    """Both ways precision='bfloat16' can multiply on the CPU, whatever this CPU has."""
    monkeypatch.setattr(precision, "_cpu_bfloat16_units", lambda: request.param == "autocast")
    return request.param


def test_bfloat16_arithmetic_follows_the_cpus_units(arithmetic):
    cpu = torch.device("cpu")
    assert precision.bfloat16_arithmetic(cpu) == arithmetic
    context = precision.forward_precision("bfloat16", cpu)
    assert isinstance(context, precision.Bfloat16Products if arithmetic == "emulated" else torch.autocast)
    assert precision.bfloat16_arithmetic(torch.device("cuda")) == "autocast"  # GPUs keep torch's kernels


PRODUCTS = {
    "baddbmm": (lambda x, w, b: torch.baddbmm(b.unsqueeze(1), x, w), (3, 64, 40), (3, 40, 24), (3, 24)),
    "bmm": (lambda x, w, b: torch.bmm(x, w) + b.unsqueeze(1), (3, 64, 40), (3, 40, 24), (3, 24)),
    "linear": (lambda x, w, b: torch.nn.functional.linear(x, w, b), (64, 40), (24, 40), (24,)),
    "conv2d": (lambda x, w, b: torch.nn.functional.conv2d(x, w, b, padding=1, groups=2), (8, 4, 7, 7), (6, 2, 3, 3),
               (6,)),
}


@pytest.mark.parametrize("name", sorted(PRODUCTS))
def test_emulated_bfloat16_products_compute_what_autocast_computes(name):
    """Forward and backward, the emulation rounds to bfloat16 where autocast does (its values are bfloat16
    values, unlike float32's) and is as close to float32 as autocast is; for matrix products its values are
    autocast's own, up to a rare last-bit difference from the order of summation. (oneDNN's bfloat16
    convolution backward on a CPU without bfloat16 units sums partly in bfloat16, so there only the
    first two hold.)"""
    f, *shapes = PRODUCTS[name]
    g = torch.Generator().manual_seed(7)
    x, w, b = (torch.randn(s, generator=g) for s in shapes)

    def run(context):
        leaves = [t.clone().requires_grad_() for t in (x, w, b)]
        with context:
            y = f(*leaves)
        loss = (y.float().relu() ** 2).mean()  # the learners cast outputs to float32 before their losses
        return [y.detach().float(), *torch.autograd.grad(loss, leaves)], y.dtype

    (auto, auto_dtype), (emu, emu_dtype) = (run(torch.autocast("cpu", dtype=torch.bfloat16)),
                                            run(precision.Bfloat16Products()))
    full, _ = run(contextlib.nullcontext())
    assert emu_dtype == auto_dtype  # bfloat16, or float32 where a float32 bias is added after the product
    for what, a, e, f32 in zip(("output", "grad x", "grad w", "grad b"), auto, emu, full):
        assert e.dtype == torch.float32  # gradients reach float32 leaves as float32
        if torch.equal(a, a.to(torch.bfloat16).float()):  # autocast rounded this one to bfloat16
            assert torch.equal(e, e.to(torch.bfloat16).float()), (name, what)
            assert not torch.equal(e, f32), (name, what)
        assert float((e - f32).abs().max()) <= 1.25 * float((a - f32).abs().max()), (name, what)
        if name != "conv2d":
            assert (a == e).float().mean() > 0.99, (name, what)


@pytest.mark.parametrize("kind", ["dqn", "drqn", "a2c"])
def test_emulated_bfloat16_learners_match_autocast(kind, monkeypatch):
    losses, grads = {}, {}
    for arith in ("autocast", "emulated"):
        monkeypatch.setattr(precision, "_cpu_bfloat16_units", lambda arith=arith: arith == "autocast")
        learner = make(kind, "bfloat16")
        fill(learner, 6 if kind == "a2c" else 40)
        batch = None if kind == "a2c" else learner.memory.sample(learner.config.batch_size)
        losses[arith], grads[arith] = loss_and_grads(learner, batch)
    assert torch.allclose(losses["emulated"], losses["autocast"], rtol=0.02, atol=1e-4)
    for a, e in zip(grads["autocast"], grads["emulated"]):
        cos = torch.nn.functional.cosine_similarity(a.flatten(), e.flatten(), dim=0)
        assert cos > 0.999, (kind, float(cos))


def test_a_run_records_its_machine_and_how_it_multiplied(tmp_path, monkeypatch):
    import json
    from helpers import tiny_dqn_config
    from pursuit_marl.training import run

    monkeypatch.setattr(precision, "_cpu_bfloat16_units", lambda: False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # emulated bfloat16 is not slower than float32: nothing to warn about
        run.train(tiny_dqn_config(precision="bfloat16", episodes=2, checkpoint_every=1), tmp_path / "a")
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    machine = summary["machine"]
    assert machine["bfloat16"] == "emulated" and machine["device"] == "cpu" and machine["torch"] == torch.__version__
    assert machine["cores"] >= 1 and machine["cpu"] and "machines" not in summary
    # the same run, stopped after one episode and resumed on another machine, lists both
    run.train(tiny_dqn_config(precision="bfloat16", episodes=1, checkpoint_every=1), tmp_path / "b")
    monkeypatch.setattr(precision, "_cpu_bfloat16_units", lambda: True)
    with pytest.warns(UserWarning, match="replay memory was not kept"):  # a finished run extended
        run.train(tiny_dqn_config(precision="bfloat16", episodes=2, checkpoint_every=1), tmp_path / "b", resume=True)
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert [m["bfloat16"] for m in summary["machines"]] == ["emulated", "autocast"]
    assert summary["machine"]["bfloat16"] == "autocast"
    run.train(tiny_dqn_config(episodes=1), tmp_path / "c")
    machine = json.loads((tmp_path / "c" / "summary.json").read_text())["machine"]
    assert "bfloat16" not in machine  # a float32 run multiplies in float32 everywhere
