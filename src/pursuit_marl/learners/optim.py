"""Adam for ensembles: each run's members stepped as tensors of their own.

An ensemble parameter holds the members of R runs in blocks along its leading axis. Adam
is element-wise, so stepping the whole tensor would be exact per member in real
arithmetic; in floating point, torch's fused kernel computes an element differently by its
place in the tensor (vector lanes for most, a scalar loop for the last few), so a member's
update would depend on what else is in the group. :class:`MemberAdam` hands the kernel
each run's block as its own tensor (a view, no copy), all in one fused call: every run is
updated exactly as it is when trained alone, at the fused kernel's speed.

State per parameter: ``exp_avg``, ``exp_avg_sq`` (the parameter's shape) and ``step``, one
count per run (they step together, so the counts are equal).
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch.optim.adam import adam as adam_step

__all__ = ["MemberAdam"]


class MemberAdam:
    """Adam (no weight decay, no amsgrad) over ensemble parameters split into ``runs`` blocks.

    Args:
        params: tensors whose leading axis is ``runs`` blocks of equal size.
        runs: R >= 1.
        lr, eps, betas: as ``torch.optim.Adam``.
        device: the parameters' device; the fused kernel is used on CPU and CUDA, the foreach
            one elsewhere.
    """

    def __init__(self, params: Sequence[torch.Tensor], runs: int, lr: float, eps: float = 1e-8,
                 betas: tuple[float, float] = (0.9, 0.999), device: torch.device | None = None) -> None:
        self.params = list(params)
        self.runs = runs
        self.lr, self.eps, self.betas = lr, eps, betas
        for p in self.params:
            if p.shape[0] % runs:
                raise ValueError(f"parameter of shape {tuple(p.shape)} does not split into {runs} runs")
        dev = torch.device(device) if device is not None else (self.params[0].device if self.params else None)
        self.fused = dev is not None and dev.type in ("cpu", "cuda")
        self.state: dict[torch.Tensor, dict[str, torch.Tensor]] = {}

    def zero_grad(self, set_to_none: bool = True) -> None:
        for p in self.params:
            if set_to_none:
                p.grad = None
            elif p.grad is not None:
                p.grad.zero_()

    def _state(self, p: torch.Tensor) -> dict[str, torch.Tensor]:
        st = self.state.get(p)
        if not st:
            st = self.state[p] = {
                "step": torch.zeros(self.runs, dtype=torch.float32, device=p.device),
                "exp_avg": torch.zeros_like(p, memory_format=torch.preserve_format),
                "exp_avg_sq": torch.zeros_like(p, memory_format=torch.preserve_format),
            }
        return st

    def blocks(self, t: torch.Tensor) -> list[torch.Tensor]:
        """The R run blocks of a parameter-shaped tensor (views)."""
        return list(t.chunk(self.runs, dim=0))

    @torch.no_grad()
    def step(self) -> None:
        params, grads, avgs, sqs, steps = [], [], [], [], []
        for p in self.params:
            if p.grad is None:
                continue
            st = self._state(p)
            params += self.blocks(p)
            grads += self.blocks(p.grad)
            avgs += self.blocks(st["exp_avg"])
            sqs += self.blocks(st["exp_avg_sq"])
            steps += list(st["step"].unbind(0))  # 0-dim views, one per run
        if not params:
            return
        beta1, beta2 = self.betas
        adam_step(params, grads, avgs, sqs, [], steps, foreach=not self.fused, fused=self.fused, amsgrad=False,
                  beta1=beta1, beta2=beta2, lr=self.lr, weight_decay=0.0, eps=self.eps, maximize=False)
