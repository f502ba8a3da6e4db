"""Tests of the EgoMAN motion expert (egoman-format.md §2.2) on tiny CPU configs."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from egoman_robot.predictor.config import MotionExpertConfig
from egoman_robot.predictor.motion_expert import (
    MotionExpert,
    flow_matching_loss,
    fm_to_positions_rotations,
    fm_to_pre,
    pre_to_fm,
    sample,
    waypoint_steps_from_tau,
)

TINY = MotionExpertConfig.small(
    cond_dim=16, image_dim=8, act_emb_dim=8, hidden_dim=32, ffn_dim=64,
    num_encoder_layers=1, num_decoder_layers=1, num_self_attn_layers=1,
    nhead=2, time_emb_dim=16, dropout=0.0,
)


@pytest.fixture(autouse=True)
def _one_thread():
    # small kernels are dominated by thread-pool overhead on a shared CPU
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def make_batch(cfg: MotionExpertConfig, B: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return dict(
        past=torch.randn(B, 5, 18, generator=g),
        waypoints=torch.randn(B, 3, 18, generator=g),
        waypoint_steps=torch.randint(0, cfg.future_steps + 1, (B, 3), generator=g),
        image_feature=torch.randn(B, cfg.image_dim, generator=g),
        action_embedding=torch.randn(B, cfg.act_emb_dim, generator=g),
        future=torch.randn(B, cfg.future_steps, 18, generator=g),
    )


def cond(b):
    return {k: b[k] for k in ("past", "waypoints", "waypoint_steps", "image_feature", "action_embedding")}


def test_shapes():
    torch.manual_seed(0)
    m = MotionExpert(TINY).eval()
    b = make_batch(TINY, 3)
    v = m(b["future"], torch.rand(3), **cond(b))
    assert v.shape == (3, 50, 18) and torch.isfinite(v).all()
    s = sample(m, **cond(b), num_samples=4, steps=3, generator=torch.Generator().manual_seed(1))
    assert s.shape == (3, 4, 50, 18) and torch.isfinite(s).all()
    # precomputed context token is accepted instead of the two features
    ctx = m.context_proj(b["image_feature"], b["action_embedding"])
    kw = {k: b[k] for k in ("past", "waypoints", "waypoint_steps")}
    v2 = m(b["future"], 0.3, context=ctx, **kw)
    v3 = m(b["future"], torch.full((3,), 0.3), **cond(b))
    torch.testing.assert_close(v2, v3)


def expected_params(c: MotionExpertConfig) -> int:
    H, F_, T = c.hidden_dim, c.ffn_dim, c.time_emb_dim
    lin = lambda i, o: i * o + o  # noqa: E731
    attn = 3 * H * H + 3 * H + H * H + H
    enc_layer = attn + lin(H, F_) + lin(F_, H) + 4 * H
    dec_layer = 2 * attn + lin(H, F_) + lin(F_, H) + 6 * H
    return (
        lin(c.image_dim, c.cond_dim) + lin(c.act_emb_dim, c.cond_dim) + lin(c.cond_dim, H)
        + lin(18, H) + c.max_positions * H + 3 * H + 2 * H  # input_proj, pos, modal, encoder_norm
        + c.num_encoder_layers * enc_layer
        + lin(18, H) + lin(T, H) + lin(H, 2 * H) + 2 * H  # noisy_proj, FiLM MLP, decoder_norm
        + c.num_self_attn_layers * enc_layer
        + c.num_decoder_layers * dec_layer
        + lin(H, 6) + lin(H, 12)
    )


def test_paper_config_param_count_and_one_step():
    cfg = MotionExpertConfig.paper()
    assert (cfg.hidden_dim, cfg.num_encoder_layers, cfg.num_decoder_layers, cfg.nhead, cfg.ffn_dim) == (
        768, 6, 6, 8, 2048)
    torch.manual_seed(0)
    m = MotionExpert(cfg)
    n = sum(p.numel() for p in m.parameters())
    assert n == expected_params(cfg)
    assert 9e7 < n < 1e8  # ~94.8M
    b = make_batch(cfg, 1)
    opt = torch.optim.AdamW(m.parameters(), lr=1e-4)
    loss = flow_matching_loss(m, b, generator=torch.Generator().manual_seed(0))
    opt.zero_grad()
    loss.backward()
    opt.step()
    assert torch.isfinite(loss)
    assert all(torch.isfinite(p).all() for p in m.parameters())


def test_film_zero_init_then_learns_time():
    torch.manual_seed(0)
    m = MotionExpert(TINY).eval()
    assert torch.count_nonzero(m.film[-1].weight) == 0 and torch.count_nonzero(m.film[-1].bias) == 0
    b = make_batch(TINY, 4)
    c = cond(b)
    with torch.no_grad():
        torch.testing.assert_close(m(b["future"], 0.1, **c), m(b["future"], 0.9, **c), rtol=0, atol=0)
    m.train()
    opt = torch.optim.Adam(m.parameters(), lr=1e-3)
    for i in range(5):
        loss = flow_matching_loss(m, b, generator=torch.Generator().manual_seed(i))
        opt.zero_grad()
        loss.backward()
        opt.step()
    m.eval()
    with torch.no_grad():
        d = (m(b["future"], 0.1, **c) - m(b["future"], 0.9, **c)).abs().max()
    assert d > 1e-4


def test_boolean_padding_mask_excludes_padded_context():
    torch.manual_seed(0)
    m = MotionExpert(TINY).eval()
    b = make_batch(TINY, 2)
    valid = torch.ones(2, 9, dtype=torch.bool)
    valid[:, 7] = False  # CONTACT waypoint padded
    x, t = b["future"], torch.tensor([0.3, 0.7])
    with torch.no_grad():
        base = m(x, t, context_valid=valid, **cond(b))
        c2 = cond(b)
        c2["waypoints"] = c2["waypoints"].clone()
        c2["waypoints"][:, 1] += 5.0  # padded slot: no effect
        torch.testing.assert_close(m(x, t, context_valid=valid, **c2), base)
        c3 = cond(b)
        c3["waypoints"] = c3["waypoints"].clone()
        c3["waypoints"][:, 2] += 5.0  # unpadded END: effect
        assert (m(x, t, context_valid=valid, **c3) - base).abs().max() > 1e-3
        # without the mask the CONTACT slot matters
        assert (m(x, t, **c2) - m(x, t, **cond(b))).abs().max() > 1e-3
    with pytest.raises(TypeError):
        m(x, t, context_valid=valid.float(), **cond(b))


def test_future_padding_mask_and_loss_ignore_padded_steps():
    torch.manual_seed(0)
    m = MotionExpert(TINY).eval()
    b = make_batch(TINY, 2)
    fv = torch.ones(2, 50, dtype=torch.bool)
    fv[:, 30:] = False
    b["future_valid"] = fv
    l1 = flow_matching_loss(m, b, generator=torch.Generator().manual_seed(3))
    b2 = dict(b, future=b["future"].clone())
    b2["future"][:, 30:] = 100.0  # padded targets: no effect on the loss
    l2 = flow_matching_loss(m, b2, generator=torch.Generator().manual_seed(3))
    torch.testing.assert_close(l1, l2)


def test_encoder_runs_once_per_sample_call():
    torch.manual_seed(0)
    m = MotionExpert(TINY).eval()
    calls = []
    h = m.encoder.register_forward_hook(lambda *a: calls.append(1))
    b = make_batch(TINY, 2)
    sample(m, **cond(b), num_samples=3, steps=7)
    h.remove()
    assert len(calls) == 1


def test_euler_one_step_is_midpoint_velocity():
    torch.manual_seed(0)
    m = MotionExpert(TINY).eval()
    b = make_batch(TINY, 2)
    K = 3
    x0 = torch.randn(2 * K, 50, 18, generator=torch.Generator().manual_seed(5))
    s = sample(m, **cond(b), num_samples=K, steps=1, x0=x0)
    rep = {k: v.repeat_interleave(K, 0) for k, v in cond(b).items()}
    with torch.no_grad():
        ref = x0 + m(x0, torch.full((2 * K,), 0.5), **rep)
    torch.testing.assert_close(s, ref.view(2, K, 50, 18))
    # the generator path draws the same x0
    s_g = sample(m, **cond(b), num_samples=K, steps=1, generator=torch.Generator().manual_seed(5))
    torch.testing.assert_close(s_g, s)


def test_layout_conversions():
    pre = np.arange(18.0)
    fm = pre_to_fm(pre)
    np.testing.assert_array_equal(fm, np.r_[0:3, 6:12, 3:6, 12:18].astype(float))
    np.testing.assert_array_equal(fm_to_pre(fm), pre)
    pt = torch.arange(36.0).view(2, 18)
    torch.testing.assert_close(fm_to_pre(pre_to_fm(pt)), pt)
    # positions / rotations
    R = np.stack([np.eye(3), np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])])
    fm = np.r_[[0.1, 0.2, 0.3], 2 * R[0, :2].ravel(), [0.4, 0.5, 0.6], R[1, :2].ravel()]
    pos, Rot = fm_to_positions_rotations(torch.tensor(fm)[None])
    np.testing.assert_allclose(pos[0], [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    np.testing.assert_allclose(Rot[0], R, atol=1e-12)
    np.testing.assert_array_equal(waypoint_steps_from_tau([0.5, 1.2], [-0.1, 0.9]), [[0, 22, 0], [0, 45, 40]])


def toy_batch(B: int, g: torch.Generator, cfg: MotionExpertConfig) -> dict[str, torch.Tensor]:
    """Straight lines per hand from START (step 0) to END (step 49); 6D fixed at identity."""
    T = cfg.future_steps
    p0 = (torch.rand(B, 2, 3, generator=g) - 0.5) * 0.4
    d = (torch.rand(B, 2, 3, generator=g) - 0.5) * 0.6
    s = torch.arange(-5, T, dtype=torch.float32) / (T - 1)  # past steps -5..-1 then 0..49
    pos = p0[:, None] + s[None, :, None, None] * d[:, None]  # (B, 55, 2, 3)
    rot = torch.tensor([1.0, 0, 0, 0, 1, 0]).expand(B, T + 5, 2, 6)
    traj = torch.cat([pos, rot], -1).reshape(B, T + 5, 18)
    fut = traj[:, 5:]
    steps = torch.tensor([0, 25, T - 1]).expand(B, 3)
    return dict(
        past=traj[:, :5], waypoints=fut[:, [0, 25, T - 1]], waypoint_steps=steps,
        image_feature=torch.zeros(B, cfg.image_dim), action_embedding=torch.zeros(B, cfg.act_emb_dim),
        future=fut,
    )


def test_toy_training_learns_lines():
    cfg = MotionExpertConfig.small(cond_dim=16, image_dim=8, act_emb_dim=8, hidden_dim=64, ffn_dim=128,
                                   time_emb_dim=32, dropout=0.0)
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)
    m = MotionExpert(cfg)
    test = toy_batch(8, torch.Generator().manual_seed(123), cfg)

    def pos_err() -> float:
        m.eval()
        s = sample(m, **cond(test), num_samples=2, steps=20, generator=torch.Generator().manual_seed(0))
        m.train()
        pos_pred, _ = fm_to_positions_rotations(s)
        pos_gt, _ = fm_to_positions_rotations(test["future"][:, None].expand_as(s))
        return float(np.linalg.norm(pos_pred - pos_gt, axis=-1).mean())  # over (B, K, 50, 2)

    err0 = pos_err()
    opt = torch.optim.AdamW(m.parameters(), lr=3e-3, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda i: min(1.0, (i + 1) / 20))
    losses = []
    for _ in range(200):
        loss = flow_matching_loss(m, toy_batch(32, g, cfg), generator=g)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(m.parameters(), 1.0)
        opt.step()
        sched.step()
        losses.append(loss.item())
    first, last = np.mean(losses[:10]), np.mean(losses[-10:])
    assert last < 0.5 * first, (first, last)
    err = pos_err()
    # 200 CPU steps bring the loss down ~90 % but not yet to cm accuracy (measured ~0.25 m vs
    # ~1.3 m untrained); the bound checks clear progress, not convergence.
    assert err < 0.35 and err < 0.35 * err0, (err0, err)


def _solve(m, b, solver, steps, x0):
    return sample(m, **cond(b), num_samples=2, steps=steps, x0=x0, solver=solver).double()


def test_euler_is_the_official_midpoint_time_sampler():
    """`euler` is x <- x + v(x, (i + 0.5)/N)/N, written out here step by step."""
    torch.manual_seed(0)
    m = MotionExpert(TINY).eval()
    b = make_batch(TINY, 2)
    x0 = torch.randn(4, 50, 18, generator=torch.Generator().manual_seed(3))
    memory, mpad = m.encode(*(torch.repeat_interleave(b[k], 2, dim=0) for k in
                              ("past", "waypoints", "waypoint_steps", "image_feature", "action_embedding")))
    x = x0.clone()
    with torch.no_grad():
        for i in range(4):
            x = x + m.decode(x, torch.full((4,), (i + 0.5) / 4), memory, mpad) / 4
        s = sample(m, **cond(b), num_samples=2, steps=4, x0=x0, solver="euler")
    torch.testing.assert_close(s.reshape(4, 50, 18), x)


def test_higher_order_solvers_converge_faster_per_evaluation():
    """On the same network and noise, with the same number of velocity evaluations (16), the
    Runge-Kutta solvers land nearer a fine solution (RK4, 64 steps) than Euler does, RK4 nearest;
    and every solver approaches the same trajectory as its steps grow."""
    torch.manual_seed(0)
    m = MotionExpert(TINY).eval()
    b = make_batch(TINY, 2)
    x0 = torch.randn(4, 50, 18, generator=torch.Generator().manual_seed(3))
    with torch.no_grad():
        fine = _solve(m, b, "rk4", 64, x0)
        error = {(s, n): float((_solve(m, b, s, n, x0) - fine).abs().max())
                 for s, n in (("euler", 16), ("midpoint", 8), ("heun", 8), ("rk4", 4), ("euler", 128))}
    assert error[("rk4", 4)] < min(error[("midpoint", 8)], error[("heun", 8)]) < error[("euler", 16)]
    assert error[("euler", 128)] < error[("euler", 16)] / 4  # first order: 8x the steps, ~8x less error
