"""Build a module from an untrusted configuration without letting it allocate without bound.

`ElementBudget` is a torch function mode that counts the tensor elements a build makes and raises
`ElementBudgetExceeded` at the first call that would take the count past the budget. Calls whose
output size follows from their arguments are charged before they run, so an oversized one is
refused instead of attempted:
- tensor factories (`torch.empty`, `zeros`, `randn`, `randint`, `arange`, `eye`, `Tensor.new_empty`, ...);
- copies (`clone`, `contiguous`, `deepcopy`: a stack of layers is a deep copy of one);
- concatenations (the sum of their inputs), repeats and tiles (the input times the repeats);
- products (`outer`, `kron`, `matmul`, `mm`, `bmm`) and every other call of two or more tensors
  (their broadcast, which can be larger than the inputs); in-place calls (`add_`) make nothing.
Any other call is charged after it runs, by the elements of the outputs that share no storage
with its inputs (views and in-place initialisation make none). The torch calls a function makes
inside itself are not seen, only the call and its result. A call costs microseconds, and,
unlike a build on the meta device, never loads torch's Python meta kernels (torch._dynamo and
sympy: seconds of imports).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch.overrides import TorchFunctionMode

# Tensor factories whose leading arguments (or `size`) are the shape.
_SHAPED = {torch.empty, torch.zeros, torch.ones, torch.randn, torch.rand, torch.full}
_SHAPED_METHODS = {torch.Tensor.new_empty, torch.Tensor.new_zeros, torch.Tensor.new_ones, torch.Tensor.new_full}
# Copies of their first argument (deepcopy: nn.TransformerEncoder's layer clones).
_COPIES = {torch.Tensor.__deepcopy__, torch.Tensor.clone, torch.clone, torch.Tensor.contiguous}
_CONCATENATIONS = {torch.cat, torch.concat, torch.stack, torch.hstack, torch.vstack, torch.dstack}
_REPEATS = {torch.Tensor.repeat, torch.tile, torch.Tensor.tile}
_OUTER = {torch.outer, torch.ger, torch.Tensor.outer, torch.kron, torch.Tensor.kron}
_MATMUL = {torch.matmul, torch.mm, torch.bmm, torch.Tensor.matmul, torch.Tensor.mm, torch.Tensor.bmm,
           torch.Tensor.__matmul__}


class ElementBudgetExceeded(RuntimeError):
    """A tensor would take the elements made so far past the budget (`needed`, `budget`)."""

    def __init__(self, needed: int, budget: int) -> None:
        super().__init__(f"building it needs more than {budget:,} tensor elements ({needed:,} so far)")
        self.needed, self.budget = needed, budget


def _ints(values: object) -> list[int] | None:
    """The values as ints (Python, numpy or 0-d tensor integers), or None when they are not all integers."""
    if not isinstance(values, torch.Size | Sequence) or isinstance(values, str):
        return None
    out = []
    for v in values:
        if isinstance(v, bool) or not hasattr(v, "__index__"):
            return None
        out.append(v.__index__())
    return out


def _shape_numel(args: Sequence) -> int | None:
    """The element count of a shape given as varargs `(2, 3)` or one sequence `((2, 3),)`."""
    flat = _ints(args)
    if flat is not None:
        return math.prod(flat)
    return _shape_numel(args[0]) if len(args) == 1 and isinstance(args[0], torch.Size | Sequence) else None


def _size_numel(args: Sequence, kwargs: dict) -> int | None:
    """A factory's shape: `size=`, or its positional shape arguments."""
    return _shape_numel(kwargs["size"]) if "size" in kwargs else _shape_numel(args)


def _randint_numel(args: tuple, kwargs: dict) -> int | None:
    """randint(high, size) or randint(low, high, size): the first sequence argument is the shape."""
    if "size" in kwargs:
        return _shape_numel(kwargs["size"])
    return next((_shape_numel(a) for a in args if isinstance(a, torch.Size | Sequence)), None)


def _arange_numel(args: tuple, kwargs: dict) -> int:
    values = dict(zip(("end",) if len(args) == 1 else ("start", "end", "step"), args))
    values.update({k: kwargs[k] for k in ("start", "end", "step") if k in kwargs})
    start, end, step = (float(values.get(k, d)) for k, d in (("start", 0), ("end", 0), ("step", 1)))
    return max(0, math.ceil((end - start) / step)) if step else 0


def _eye_numel(args: tuple, kwargs: dict) -> int:
    n = args[0] if args else kwargs.get("n", 0)
    m = args[1] if len(args) > 1 and not isinstance(args[1], torch.Tensor) else kwargs.get("m", n)
    return int(n) * int(m)


def _tensors(values) -> list[torch.Tensor]:
    return [t for a in values for t in (a if isinstance(a, list | tuple) else (a,)) if isinstance(t, torch.Tensor)]


def _matmul_numel(a: torch.Tensor, b: torch.Tensor) -> int:
    if a.dim() >= 2 and b.dim() >= 2:
        batch = torch.broadcast_shapes(a.shape[:-2], b.shape[:-2])
        return math.prod(batch) * a.shape[-2] * b.shape[-1]
    return a.numel() + b.numel()  # a vector on either side: the output is at most the other's size


def _repeat_numel(args: tuple, kwargs: dict) -> int | None:
    source = args[0]
    reps = _shape_numel(kwargs["dims"] if "dims" in kwargs else args[1:])  # (t, 2, 3) or (t, (2, 3))
    return None if reps is None else source.numel() * reps


def _repeat_interleave_numel(args: tuple, kwargs: dict) -> int | None:
    source = args[0]
    repeats = args[1] if len(args) > 1 else kwargs.get("repeats")
    if isinstance(repeats, torch.Tensor):  # per-element counts: at most the largest for every element
        return source.numel() * int(repeats.max()) if repeats.numel() else 0
    return source.numel() * int(repeats) if repeats is not None and hasattr(repeats, "__index__") else None


def planned_numel(func, args: tuple, kwargs: dict) -> int | None:
    """The elements `func(*args, **kwargs)` will newly allocate, judged before it runs: 0 where it
    makes nothing beyond its inputs, None where only its result can tell."""
    if func in _SHAPED:
        return _size_numel(args[:1] if func is torch.full else args, kwargs)
    if func in _SHAPED_METHODS:
        return _size_numel(args[1:2] if func is torch.Tensor.new_full else args[1:], kwargs)
    if func is torch.randint:
        return _randint_numel(args, kwargs)
    if func in _COPIES:
        return args[0].numel()
    if func is torch.arange:
        return _arange_numel(args, kwargs)
    if func is torch.eye:
        return _eye_numel(args, kwargs)
    if func is torch.linspace or func is torch.logspace:
        return int(args[2]) if len(args) > 2 else int(kwargs.get("steps", 0))
    if func in _REPEATS:
        return _repeat_numel(args, kwargs)
    if func is torch.repeat_interleave or func is torch.Tensor.repeat_interleave:
        return _repeat_interleave_numel(args, kwargs)
    tensors = _tensors((*args, *kwargs.values()))
    if func in _CONCATENATIONS:
        return sum(t.numel() for t in tensors)
    if func in _OUTER and len(tensors) >= 2:
        return tensors[0].numel() * tensors[1].numel()
    if func in _MATMUL and len(tensors) >= 2:
        return _matmul_numel(tensors[0], tensors[1])
    if len(tensors) >= 2:
        if getattr(func, "__name__", "").endswith("_"):  # in place: into its first argument
            return 0
        try:
            return math.prod(torch.broadcast_shapes(*(t.shape for t in tensors)))
        except RuntimeError:  # not a broadcast: judged by its result
            return None
    return None


def _storage_ptr(t: torch.Tensor) -> int | None:
    try:
        return t.untyped_storage().data_ptr()
    except (RuntimeError, NotImplementedError):  # no storage of its own (sparse, nested)
        return None


def _made_numel(result: object, inputs: set[int | None]) -> int:
    """The elements of `result`'s tensors whose storage none of the inputs (storage pointers) has."""
    return sum(t.numel() for t in _tensors((result,)) if (ptr := _storage_ptr(t)) is None or ptr not in inputs)


class ElementBudget(TorchFunctionMode):
    """`with ElementBudget(n): build()` refuses the call that would take the elements made inside
    past `n` (ElementBudgetExceeded), before it runs wherever its size can be judged from its
    arguments; `used` counts them."""

    def __init__(self, budget: int) -> None:
        super().__init__()
        self.budget, self.used = budget, 0

    def _charge(self, n: int) -> None:
        self.used += n
        if self.used > self.budget:
            raise ElementBudgetExceeded(self.used, self.budget)

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        planned = planned_numel(func, args, kwargs)
        if planned is not None:
            self._charge(planned)
            return func(*args, **kwargs)
        inputs = {_storage_ptr(t) for t in _tensors((*args, *kwargs.values()))}
        result = func(*args, **kwargs)
        self._charge(_made_numel(result, inputs))
        return result
