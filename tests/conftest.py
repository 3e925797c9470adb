"""Test-wide settings."""

import torch

# One intra-op thread: tests are many small ops, where a second thread only adds contention.
torch.set_num_threads(1)
