"""The suction-failure network g_θ: an MLP with ELU hidden layers and a sigmoid output.

Input of one sample: the ``h`` specific-force samples of a window (tool frame ``suction_tool``,
m/s², 3 components each, oldest first, so ``x[3j:3j+3] = s_j``) followed by the held mass (kg):
``3h + 1`` numbers, *unnormalised*. The input normalisation (mean and standard deviation per input,
fitted on the training split) is part of the module as buffers, so the gradient of the output with
respect to the physical input is exact through autograd. Output: the failure probability in
[0, 1]. ELU keeps the input gradient continuous, which the SQP linearisation needs (paper §4.2).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

INPUT_DEFINITION = "specific_force_tool_window_oldest_first+mass_kg"


def input_size(h: int) -> int:
    """Number of inputs of a network with history ``h``: 3 per specific-force sample + mass."""
    return 3 * h + 1


class SuctionMLP(nn.Module):
    """ELU MLP ``(B, 3h+1) -> (B,)`` failure probability; :meth:`logits` gives the pre-sigmoid.

    ``hidden_sizes`` e.g. ``(64, 64)``. ``input_mean`` / ``input_std`` buffers (3h+1,) hold the
    normalisation (identity until :meth:`set_normalisation` is called).
    """

    def __init__(self, h: int, hidden_sizes: Sequence[int]) -> None:
        super().__init__()
        if int(h) < 1:
            raise ValueError(f"history h must be >= 1, got {h}")
        hidden = [int(n) for n in hidden_sizes]
        if not hidden or any(n < 1 for n in hidden):
            raise ValueError(f"hidden_sizes must be positive integers, got {list(hidden_sizes)}")
        self.h = int(h)
        self.hidden_sizes = tuple(hidden)
        n_in = input_size(self.h)
        layers: list[nn.Module] = []
        width = n_in
        for n in hidden:
            layers += [nn.Linear(width, n), nn.ELU()]
            width = n
        layers.append(nn.Linear(width, 1))
        self.net = nn.Sequential(*layers)
        self.register_buffer("input_mean", torch.zeros(n_in))
        self.register_buffer("input_std", torch.ones(n_in))

    @property
    def n_inputs(self) -> int:
        return input_size(self.h)

    def set_normalisation(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        """Set the (3h+1,) input mean and standard deviation (std floored at 1e-6)."""
        mean = torch.as_tensor(mean, dtype=self.input_mean.dtype).reshape(-1)
        std = torch.as_tensor(std, dtype=self.input_std.dtype).reshape(-1)
        if mean.shape != (self.n_inputs,) or std.shape != (self.n_inputs,):
            raise ValueError(
                f"normalisation must have {self.n_inputs} entries, got {mean.shape}, {std.shape}"
            )
        self.input_mean.copy_(mean)
        self.input_std.copy_(torch.clamp(std, min=1e-6))

    def logits(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 3h+1) physical inputs -> (B,) logits."""
        return self.net((x - self.input_mean) / self.input_std).squeeze(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 3h+1) physical inputs -> (B,) failure probability."""
        return torch.sigmoid(self.logits(x))
