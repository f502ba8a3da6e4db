"""The element budget charges what a build allocates before it allocates it, and refuses in time."""

import copy

import pytest
import torch
from torch import nn

from egoman_robot.predictor.element_budget import ElementBudget, ElementBudgetExceeded, planned_numel


@pytest.mark.parametrize(("make", "numel"), [
    (lambda: torch.empty(3, 4), 12),
    (lambda: torch.zeros((5, 6)), 30),
    (lambda: torch.randn(size=(2, 7)), 14),
    (lambda: torch.full((4, 4), 1.5), 16),
    (lambda: torch.arange(10), 10),
    (lambda: torch.arange(2, 11, 3), 3),
    (lambda: torch.ones(8).new_zeros((3, 3)), 8 + 9),
    (lambda: torch.ones(6)[:, None] * torch.ones(5)[None, :], 6 + 5 + 30),  # a broadcast grows
    (lambda: torch.ones(6) * 2.0, 6),  # one tensor: its size, not charged again
    (lambda: copy.deepcopy(torch.ones(9)), 9 + 9),
    (lambda: nn.Linear(16, 8), 16 * 8 + 8),
])
def test_what_is_charged_is_what_is_made(make, numel):
    with ElementBudget(10**9) as budget:
        make()
    assert budget.used == numel


def test_a_stack_of_layers_is_charged_every_copy():
    layer = nn.TransformerEncoderLayer(32, 4, dim_feedforward=64, batch_first=True)
    one = sum(p.numel() for p in layer.parameters())
    with ElementBudget(10**9) as budget:
        stack = nn.TransformerEncoder(layer, num_layers=5, enable_nested_tensor=False)
    assert sum(p.numel() for p in stack.parameters()) == 5 * one
    assert budget.used >= 5 * one


def test_the_tensor_past_the_budget_is_refused_before_it_is_made():
    with pytest.raises(ElementBudgetExceeded, match=r"more than 1,000 tensor elements \(1,000,000,000,100 so far\)"):
        with ElementBudget(1000):
            torch.zeros(100)
            torch.empty(10**6, 10**6)  # 4 TB: refused, never attempted


def test_a_broadcast_is_judged_before_it_runs():
    assert planned_numel(torch.mul, (torch.ones(4, 1), torch.ones(1, 3)), {}) == 12
    assert planned_numel(torch.Tensor.add_, (torch.ones(4), torch.ones(4)), {}) == 0  # in place
    assert planned_numel(torch.cat, ((torch.ones(2), torch.ones(3)),), {}) == 5  # not a broadcast: the inputs' size
