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
    (lambda: torch.ones(6) * 2.0, 6 + 6),  # one tensor: its new result, charged after it runs
    (lambda: torch.ones(6).view(2, 3), 6),  # a view makes nothing
    (lambda: torch.ones(6).uniform_(), 6),  # nor does initialisation in place
    (lambda: torch.randint(0, 10, (3, 4)), 12),
    (lambda: torch.randint(10, size=(5,)), 5),
    (lambda: torch.arange(end=4), 4),
    (lambda: torch.arange(start=2, end=11, step=3), 3),
    (lambda: torch.eye(3, m=5), 15),
    (lambda: torch.ones(4).repeat(3, 2), 4 + 24),
    (lambda: torch.tile(torch.ones(4), (2, 2)), 4 + 16),
    (lambda: torch.ones(4).repeat_interleave(3), 4 + 12),
    (lambda: torch.cat([torch.ones(5)] * 3), 5 + 15),  # every input, not one of the same shape
    (lambda: torch.ones(5, 7) @ torch.ones(7, 9), 35 + 63 + 45),
    (lambda: torch.outer(torch.ones(10), torch.ones(9)), 19 + 90),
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


def test_an_expansion_of_one_tensor_is_refused_before_it_runs():
    """A repeat or an outer product far past the budget: refused by the budget, not by the allocator."""
    for expand in (lambda t: t.repeat(10**6, 10**6), lambda t: torch.outer(t, torch.ones(10**9)),
                   lambda t: torch.tile(t, (10**7, 10**7))):
        with pytest.raises(ElementBudgetExceeded):
            with ElementBudget(10**8):
                expand(torch.ones(10))


def test_the_shipped_build_is_charged_before_it_allocates():
    """Building the shipped predictor: the budget counts at least what the model holds, and nearly
    all of it is charged before the calls that made it ran (only small results after)."""
    from egoman_robot.predictor.config import PredictorConfig
    from egoman_robot.predictor.model import EgomanModel
    from egoman_robot.predictor.predict import ASSET_CHECKPOINT

    config = PredictorConfig.from_dict(torch.load(ASSET_CHECKPOINT, weights_only=True)["config"])

    class Recording(ElementBudget):
        after = 0

        def __torch_function__(self, func, types, args=(), kwargs=None):
            if planned_numel(func, args, kwargs or {}) is None:
                before = self.used
                result = super().__torch_function__(func, types, args, kwargs)
                Recording.after += self.used - before
                return result
            return super().__torch_function__(func, types, args, kwargs)

    with Recording(10**9) as budget:
        model = EgomanModel(config)
    held = sum(t.numel() for t in (*model.parameters(), *model.buffers()))
    assert budget.used >= held
    assert Recording.after < 0.01 * held
