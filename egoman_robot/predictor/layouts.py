"""Layout conversions for the EgoMAN motion expert (egoman-format.md §1.6, §2.3, §2.4).

* FM layout (motion-expert tokens, ``ori_pred_wrist_pose``): ``[L_xyz, L_6d, R_xyz, R_6d]``.
* pre layout (``pre_wrist_pose``): ``[L_xyz, R_xyz, L_6d, R_6d]``.
* 19-d waypoint head output (``pred_start/contact/end``): ``[τ, L_xyz, R_xyz, L_6d, R_6d]``.

Functions accept numpy arrays or torch tensors (and return the same kind), except
:func:`fm_to_positions_rotations`, which always returns numpy.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from egoman_robot.egoman.rotations import rot6d_rows_to_matrix

FRAMES_PER_TAU = 45  # τ = 1 <-> 4.5 s <-> future frame 45 at 10 Hz (§1.6)

# index maps: fm[..., i] = pre[..., _PRE_TO_FM[i]]
_PRE_TO_FM = np.r_[0:3, 6:12, 3:6, 12:18]
_FM_TO_PRE = np.argsort(_PRE_TO_FM)

XYZ_DIMS = (0, 1, 2, 9, 10, 11)  # FM-layout position dims
ROT_DIMS = (3, 4, 5, 6, 7, 8, 12, 13, 14, 15, 16, 17)  # FM-layout 6D dims


def _take(x: Any, idx: np.ndarray) -> Any:
    if x.shape[-1] != 18:
        raise ValueError(f"expected a (..., 18) array, got shape {tuple(x.shape)}")
    try:
        import torch

        if isinstance(x, torch.Tensor):
            return x[..., torch.as_tensor(idx, device=x.device)]
    except ImportError:  # pragma: no cover
        pass
    return np.asarray(x)[..., idx]


def pre_to_fm(pre: Any) -> Any:
    """``[L_xyz, R_xyz, L_6d, R_6d]`` (…, 18) -> ``[L_xyz, L_6d, R_xyz, R_6d]`` (…, 18)."""
    return _take(pre, _PRE_TO_FM)


def fm_to_pre(fm: Any) -> Any:
    """Inverse of :func:`pre_to_fm`."""
    return _take(fm, _FM_TO_PRE)


def pred19_to_fm(pred: Any) -> tuple[Any, Any]:
    """Waypoint head output (…, 19) -> (τ (…), FM 18-vector (…, 18))."""
    if pred.shape[-1] != 19:
        raise ValueError(f"expected a (..., 19) array, got shape {tuple(pred.shape)}")
    return pred[..., 0], pre_to_fm(pred[..., 1:])


def waypoint_steps_from_tau(tau_contact: Any, tau_end: Any) -> np.ndarray:
    """(…), (…) -> (…, 3) int64 steps ``[0, round(45·clip τ_c), round(45·clip τ_e)]`` (§2.3).

    START is always step 0 (its τ is never supervised). Rounding is half-to-even (np.rint).
    """
    tc = np.rint(FRAMES_PER_TAU * np.clip(np.asarray(tau_contact, dtype=np.float64), 0.0, 1.0))
    te = np.rint(FRAMES_PER_TAU * np.clip(np.asarray(tau_end, dtype=np.float64), 0.0, 1.0))
    return np.stack([np.zeros_like(tc), tc, te], axis=-1).astype(np.int64)


def fm_to_positions_rotations(fm: Any) -> tuple[np.ndarray, np.ndarray]:
    """FM layout (…, 18) -> positions (…, 2, 3) and rotations R_cam<-wrist (…, 2, 3, 3).

    The raw row-6D is Gram-Schmidt orthonormalised (§2.2 post-processing). Hands are [L, R].
    """
    if hasattr(fm, "detach"):
        fm = fm.detach().cpu().numpy()
    fm = np.asarray(fm, dtype=np.float64)
    if fm.shape[-1] != 18:
        raise ValueError(f"expected a (..., 18) array, got shape {fm.shape}")
    per_hand = fm.reshape(fm.shape[:-1] + (2, 9))
    return per_hand[..., :3].copy(), rot6d_rows_to_matrix(per_hand[..., 3:])
