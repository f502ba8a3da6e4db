"""Synthetic EgoMAN prediction records in the official layout (egoman-format.md §1.6)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation


def skewed_rot6d(R: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Row-6D of R, scaled and sheared like the raw network output, so Gram-Schmidt has work to do."""
    a1 = R[..., 0, :] * rng.uniform(0.7, 1.4, R.shape[:-2] + (1,))
    a2 = R[..., 1, :] * rng.uniform(0.7, 1.4, R.shape[:-2] + (1,)) + 0.3 * a1
    return np.concatenate([a1, a2], axis=-1)


def random_rotations(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    n = int(np.prod(shape))
    return Rotation.random(n, random_state=rng).as_matrix().reshape(shape + (3, 3))


@pytest.fixture
def synthetic():
    """A valid record (K=4, contact tau 0.2 -> step 9, end tau 0.5 -> step 22) plus its true values."""
    rng = np.random.default_rng(7)
    K = 4
    traj_R = random_rotations(rng, (K, 50, 2))
    traj_p = rng.normal([0.5, 0.0, 0.4], 0.1, (K, 50, 2, 3))
    traj = np.concatenate([traj_p, skewed_rot6d(traj_R, rng)], axis=-1).reshape(K, 50, 18)
    wp_R = random_rotations(rng, (3, 2))
    wp_p = rng.normal([0.5, 0.0, 0.4], 0.1, (3, 2, 3))
    wp_6d = skewed_rot6d(wp_R, rng)
    past_R = random_rotations(rng, (5, 2))
    past_p = rng.normal([0.5, 0.0, 0.4], 0.1, (5, 2, 3))
    pre = np.concatenate([past_p.reshape(5, 6), skewed_rot6d(past_R, rng).reshape(5, 12)], axis=1)
    taus = [-0.17, 0.2, 0.5]  # START's tau is garbage in real files too
    record = {
        "intention": "pour water with right hand",
        "question": "Where will the hands move to pour water with right hand?<HOI_QUERY>",
        "image": "pour_water.jpg",
        "pre_wrist_pose": pre,
        "wrist_pose": np.full((3, 23), -1000.0),
        "prediction": "<ACT><START><CONTACT><END><|im_end|>",
        **{
            name: [tau, *wp_p[i].reshape(6), *wp_6d[i].reshape(12)]
            for i, (name, tau) in enumerate(zip(["pred_start", "pred_contact", "pred_end"], taus))
        },
        "pred_act_emb": list(rng.normal(size=768) / np.sqrt(768)),
        "ori_pred_wrist_pose": traj.astype(np.float32),
    }
    truth = dict(traj_R=traj_R, traj_p=traj_p, wp_R=wp_R, wp_p=wp_p, past_R=past_R, past_p=past_p)
    return record, truth
