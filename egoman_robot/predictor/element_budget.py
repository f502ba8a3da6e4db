"""Build a module from an untrusted configuration without letting it allocate without bound.

`ElementBudget` is a torch function mode: every tensor factory (`torch.empty`, `zeros`, `randn`,
`arange`, `Tensor.new_empty`, ...), every copy (`clone`, `deepcopy`: a stack of layers is a deep
copy of one) and every operation of two or more tensors (whose broadcast can be larger than its
inputs) is charged its output's element count before it runs, and the first one that would pass
the budget raises `ElementBudgetExceeded` instead of allocating. Other operations (views, in-place
initialisation, one-tensor arithmetic) make at most their input's size and are not charged. It
costs microseconds a call and, unlike a build on the meta device, never loads torch's Python meta
kernels (torch._dynamo and sympy: seconds of imports).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch.overrides import TorchFunctionMode

# Tensor factories whose leading arguments (or `size`) are the shape.
_SHAPED = {torch.empty, torch.zeros, torch.ones, torch.randn, torch.rand, torch.full}
_SHAPED_METHODS = {torch.Tensor.new_empty, torch.Tensor.new_zeros, torch.Tensor.new_ones, torch.Tensor.new_full}
_SHAPELESS = {torch.randint: 1}  # the shape after this many leading arguments (randint(high, size))
# Copies of their first argument (deepcopy: nn.TransformerEncoder's layer clones).
_COPIES = {torch.Tensor.__deepcopy__, torch.Tensor.clone, torch.clone, torch.Tensor.contiguous}


class ElementBudgetExceeded(RuntimeError):
    """A tensor would take the elements made so far past the budget (`needed`, `budget`)."""

    def __init__(self, needed: int, budget: int) -> None:
        super().__init__(f"building it needs more than {budget:,} tensor elements ({needed:,} so far)")
        self.needed, self.budget = needed, budget


def _numel(shape: object) -> int | None:
    if isinstance(shape, torch.Size | Sequence) and all(isinstance(s, int) for s in shape):
        return math.prod(shape)
    return None


def _shape_numel(args: tuple) -> int | None:
    """The element count of a factory's shape given as varargs `(2, 3)` or one sequence `((2, 3),)`."""
    if args and all(isinstance(a, int) for a in args):
        return math.prod(args)
    return _numel(args[0]) if args else None


def _arange_numel(args: tuple, kwargs: dict) -> int:
    values = [*args[:3]]
    start, end, step = (0, values[0], 1) if len(values) == 1 else (values + [1])[:3]
    end = kwargs.get("end", end)
    return max(0, math.ceil((float(end) - float(start)) / float(kwargs.get("step", step))))


def planned_numel(func, args: tuple, kwargs: dict) -> int:
    """The elements `func(*args, **kwargs)` may newly allocate, judged before it runs (0: none
    beyond its inputs' size)."""
    if func in _SHAPED:
        n = _numel(kwargs["size"]) if "size" in kwargs else _shape_numel(args[:1] if func is torch.full else args)
        return n or 0
    if func in _SHAPED_METHODS:
        return (_numel(kwargs["size"]) if "size" in kwargs else _shape_numel(args[1:2] if func is
                torch.Tensor.new_full else args[1:])) or 0
    if func in _SHAPELESS:
        return (_numel(kwargs["size"]) if "size" in kwargs else _shape_numel(args[_SHAPELESS[func]:])) or 0
    if func in _COPIES:
        return args[0].numel()
    if func is torch.arange:
        return _arange_numel(args, kwargs)
    if func in (torch.eye,):
        return args[0] * (args[1] if len(args) > 1 and isinstance(args[1], int) else args[0])
    if func is torch.linspace or func is torch.logspace:
        return int(args[2]) if len(args) > 2 else int(kwargs.get("steps", 0))
    shapes = [t.shape for a in (*args, *kwargs.values()) for t in (a if isinstance(a, list | tuple) else (a,))
              if isinstance(t, torch.Tensor)]
    if len(shapes) >= 2 and not getattr(func, "__name__", "").endswith("_"):
        try:
            return math.prod(torch.broadcast_shapes(*shapes))
        except RuntimeError:  # not a broadcast (a matrix product, a concatenation): its inputs' size
            return sum(math.prod(s) for s in shapes)
    return 0


class ElementBudget(TorchFunctionMode):
    """`with ElementBudget(n): build()` refuses, before it allocates, the tensor that would take the
    elements made inside past `n` (ElementBudgetExceeded); `used` counts them."""

    def __init__(self, budget: int) -> None:
        super().__init__()
        self.budget, self.used = budget, 0

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        self.used += planned_numel(func, args, kwargs)
        if self.used > self.budget:
            raise ElementBudgetExceeded(self.used, self.budget)
        return func(*args, **kwargs)
