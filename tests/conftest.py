"""Test-wide settings, and the fixtures that several test files use."""

import pytest
import torch

# One intra-op thread: tests are many small ops, where a second thread only adds contention.
torch.set_num_threads(1)


@pytest.fixture
def no_cuda(monkeypatch):
    """A machine without CUDA, whatever this one has."""
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
