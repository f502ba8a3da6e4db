"""Layout conversions for the EgoMAN motion expert (egoman-format.md §1.6, §2.3, §2.4).

The layouts themselves (FM, pre, 19-d waypoint, 23-d row) and their one splitter each are in
egoman.format; here are the conversions the model needs on batches:

* pre <-> FM reordering of (…, 18) vectors,
* the 19-d waypoint head output -> τ and an FM vector,
* the waypoint steps [0, contact, end] of a batch of τs,
* FM vectors -> positions and Gram-Schmidt'ed rotations.

Functions accept numpy arrays or torch tensors (and return the same kind), except
:func:`waypoint_steps_from_tau` and :func:`fm_to_positions_rotations`, which return numpy.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from egoman_robot.egoman.format import FM_TO_PRE, POSE_DIM, PRE_TO_FM, WAYPOINT_DIM, split_fm, tau_to_step
from egoman_robot.egoman.rotations import rot6d_rows_to_matrix


def _take(x: Any, idx: tuple[int, ...]) -> Any:
    if x.shape[-1] != POSE_DIM:
        raise ValueError(f"expected a (..., {POSE_DIM}) array, got shape {tuple(x.shape)}")
    try:
        import torch

        if isinstance(x, torch.Tensor):
            return x[..., torch.as_tensor(idx, device=x.device)]
    except ImportError:  # pragma: no cover
        pass
    return np.asarray(x)[..., np.asarray(idx)]


def pre_to_fm(pre: Any) -> Any:
    """``[L_xyz, R_xyz, L_6d, R_6d]`` (…, 18) -> ``[L_xyz, L_6d, R_xyz, R_6d]`` (…, 18)."""
    return _take(pre, PRE_TO_FM)


def fm_to_pre(fm: Any) -> Any:
    """Inverse of :func:`pre_to_fm`."""
    return _take(fm, FM_TO_PRE)


def pred19_to_fm(pred: Any) -> tuple[Any, Any]:
    """Waypoint head output (…, 19) -> (τ (…), FM 18-vector (…, 18))."""
    if pred.shape[-1] != WAYPOINT_DIM:
        raise ValueError(f"expected a (..., {WAYPOINT_DIM}) array, got shape {tuple(pred.shape)}")
    return pred[..., 0], pre_to_fm(pred[..., 1:])


def waypoint_steps_from_tau(tau_contact: Any, tau_end: Any) -> np.ndarray:
    """(…), (…) -> (…, 3) int64 steps ``[0, tau_to_step(τ_c), tau_to_step(τ_e)]`` (§2.3).

    START is always step 0 (its τ is never supervised); no horizon cut (format.trusted_steps).
    """
    tc, te = tau_to_step(tau_contact), tau_to_step(tau_end)
    return np.stack([np.zeros_like(tc), tc, te], axis=-1).astype(np.int64)


def fm_to_positions_rotations(fm: Any) -> tuple[np.ndarray, np.ndarray]:
    """FM layout (…, 18) -> positions (…, 2, 3) and rotations R_cam<-wrist (…, 2, 3, 3).

    The raw row-6D is Gram-Schmidt orthonormalised (§2.2 post-processing). Hands are [L, R].
    """
    if hasattr(fm, "detach"):
        fm = fm.detach().cpu().numpy()
    fm = np.asarray(fm, dtype=np.float64)
    if fm.shape[-1] != POSE_DIM:
        raise ValueError(f"expected a (..., {POSE_DIM}) array, got shape {fm.shape}")
    pos, six = split_fm(fm)
    return pos.copy(), rot6d_rows_to_matrix(six)
