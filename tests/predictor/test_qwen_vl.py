"""QwenVLBackbone on tiny randomly initialised Qwen2.5-VL / Qwen3-VL models (no downloads)."""

import json

import pytest
import torch
from tiny_qwen import tiny_qwen_vl, tiny_tokenizer  # loaded by path in tests/predictor/conftest.py

from egoman_robot.egoman.format import ANSWER, MISSING, question_for
from egoman_robot.egoman.format import TRAJECTORY_TOKENS as TOKENS
from egoman_robot.errors import EgomanError
from egoman_robot.predictor.backbones.qwen_vl import (
    IM_END,
    QwenVLBackbone,
    _to_uint8_hwc,
    prompt_text,
)
from egoman_robot.predictor.reasoning import (
    SPECIAL_TOKENS,
    ReasoningModule,
    reasoning_loss,
)

torch.set_num_threads(1)

KINDS = ("qwen2_5_vl", "qwen3_vl")
HIDDEN = 64


def make_batch(seed: int = 0, B: int = 2) -> dict:
    g = torch.Generator().manual_seed(seed)
    intents = ["open the cabinet with right hand", "pick cup", "pour water into the glass with both hands"]
    return {"image": torch.rand(B, 3, 64, 64, generator=g),
            "question": [question_for(intents[i % len(intents)]) for i in range(B)],  # different lengths
            "past": torch.randn(B, 5, 18, generator=g)}


def make_targets(B: int = 2, seed: int = 1) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    wp = torch.randn(B, 3, 23, generator=g) * 0.2
    wp[:, :, 7:11] = torch.rand(B, 3, 4, generator=g) * 1408
    wp[:, 0, 0] = MISSING  # START has no time target
    wp[0, 1, 7:9] = MISSING  # one invisible wrist
    wp[:, :, 0].clamp_(min=MISSING)
    return wp, torch.randn(B, 384, generator=g)


@pytest.fixture(params=KINDS)
def kind(request):
    return request.param


@pytest.mark.parametrize("k", KINDS)
def test_forward_and_reasoning_module(k):
    bb = tiny_qwen_vl(k)
    assert bb.hidden_dim == HIDDEN and bb.image_dim == HIDDEN
    batch = make_batch()
    out = bb(batch)
    assert out.hidden.shape == (2, 4, HIDDEN) and torch.isfinite(out.hidden).all()
    assert out.image_feature.shape == (2, HIDDEN) and torch.isfinite(out.image_feature).all()
    assert torch.isfinite(out.aux_loss) and out.aux_loss.item() > 0

    rm = ReasoningModule(bb, act_dim=384)
    rm.train()
    tokens, out = rm(batch)
    assert tokens.waypoints.shape == (2, 3, 23)
    assert tokens.action_embedding.shape == (2, 384)
    torch.testing.assert_close(tokens.action_embedding.norm(dim=-1), torch.ones(2))
    wp, act = make_targets()
    loss, parts = reasoning_loss(tokens, out, wp, act, image_size=1408.0)
    assert torch.isfinite(loss) and "ce" in parts
    loss.backward()

    def has_grad(module):
        return any(p.grad is not None and p.grad.abs().sum() > 0 for p in module.parameters())

    assert has_grad(bb.past_encoder)
    assert has_grad(rm.start_head) and has_grad(rm.contact_head) and has_grad(rm.end_head) and has_grad(rm.act_head)
    lm = bb.inner.language_model
    assert has_grad(lm.layers[0]) and has_grad(lm.embed_tokens) and has_grad(bb.lm_head)
    assert all(p.grad is None for p in bb.visual.parameters())  # frozen


def test_aux_loss_supervises_only_the_answer(kind):
    bb = tiny_qwen_vl(kind)
    batch = make_batch()
    with torch.no_grad():
        out = bb(batch)
        enc = bb.encode(batch)
        o, _ = bb._prefill(enc, batch["past"], use_cache=False)
        logits = bb.lm_head(o.last_hidden_state).float()
    ids = enc["input_ids"]
    L = ids.shape[1]
    # left padding: every sample ends "... <|im_start|>assistant\n <ACT><START><CONTACT><END><|im_end|> \n"
    tgt = ids[:, L - 6:L - 1]
    assert tgt[0].tolist() == [bb.special_token_ids[t] for t in TOKENS] + [bb.im_end_id]
    manual = torch.nn.functional.cross_entropy(logits[:, L - 7:L - 2].reshape(-1, logits.shape[-1]), tgt.reshape(-1))
    torch.testing.assert_close(out.aux_loss, manual)


def test_past_motion_and_image_are_used(kind):
    bb = tiny_qwen_vl(kind)
    batch = make_batch()
    with torch.no_grad():
        h0 = bb(batch).hidden
        h_again = bb(batch).hidden
        moved = dict(batch, past=batch["past"] + 0.5)
        h_past = bb(moved).hidden
        other = dict(batch, image=torch.rand(2, 3, 64, 64, generator=torch.Generator().manual_seed(9)))
        o_img = bb(other)
    torch.testing.assert_close(h0, h_again)
    assert (h_past - h0).abs().max() > 1e-4
    assert (o_img.hidden - h0).abs().max() > 1e-4
    assert (o_img.image_feature - bb(batch).image_feature).abs().max() > 1e-4


def test_precomputed_image_feature_is_passed_through():
    bb = tiny_qwen_vl("qwen2_5_vl", image_feature_dim=1024)
    assert bb.image_dim == 1024
    batch = make_batch()
    feat = torch.randn(2, 1024)
    out = bb(dict(batch, image_feature=feat))
    torch.testing.assert_close(out.image_feature, feat)
    with pytest.raises(EgomanError):
        bb(dict(batch, image_feature=torch.randn(2, 7)))


def test_hidden_positions_precede_the_four_tokens(kind):
    bb = tiny_qwen_vl(kind)
    batch = make_batch(B=3)
    pos, ids = bb.token_positions(batch)
    want = [bb.special_token_ids[t] for t in TOKENS]
    for b in range(3):
        assert [ids[b, p + 1].item() for p in pos[b]] == want
    # and they are the states forward() returns (recomputed from the full sequence)
    with torch.no_grad():
        enc = bb.encode(batch)
        o, _ = bb._prefill(enc, batch["past"], use_cache=False)
        h = bb(batch).hidden
    torch.testing.assert_close(h, o.last_hidden_state[torch.arange(3)[:, None], pos])
    # the padding does not change a sample's states: sample 1 alone gives the same
    single = {k: v[1:2] for k, v in batch.items()}
    with torch.no_grad():
        torch.testing.assert_close(bb(single).hidden[0], h[1], atol=1e-5, rtol=1e-4)


def test_training_lowers_the_loss(kind):
    torch.manual_seed(0)
    rm = ReasoningModule(tiny_qwen_vl(kind), act_dim=384, head_hidden=64)
    rm.train()
    batch = make_batch()
    wp, act = make_targets()
    opt = torch.optim.AdamW([p for p in rm.parameters() if p.requires_grad], lr=2e-3)
    losses = []
    for _ in range(15):
        tokens, out = rm(batch)
        loss, _ = reasoning_loss(tokens, out, wp, act, image_size=1408.0)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.7 * losses[0], losses


def test_special_tokens_official_order_and_frozen_vision(kind):
    base = len(tiny_tokenizer())
    bb = tiny_qwen_vl(kind)
    assert [bb.special_token_ids[t] for t in SPECIAL_TOKENS] == list(range(base, base + len(SPECIAL_TOKENS)))
    assert bb.model.get_input_embeddings().weight.shape[0] == len(bb.tokenizer) == base + 9
    assert bb.lm_head.weight.shape[0] == base + 9
    for t in SPECIAL_TOKENS:  # each is one token
        assert bb.tokenizer(t, add_special_tokens=False).input_ids == [bb.special_token_ids[t]]
    assert not any(p.requires_grad for p in bb.visual.parameters())
    assert all(p.requires_grad for p in bb.inner.language_model.parameters())
    unfrozen = tiny_qwen_vl(kind, freeze_vision=False)
    assert all(p.requires_grad for p in unfrozen.visual.parameters())


def test_save_and_reload_round_trip(kind, tmp_path):
    bb = tiny_qwen_vl(kind)
    with torch.no_grad():  # make the past encoder's state differ from a fresh one
        for p in bb.past_encoder.parameters():
            p.add_(0.01)
    batch = make_batch()
    with torch.no_grad():
        ref = bb(batch)
    bb.save_pretrained(tmp_path / "ckpt")
    re = QwenVLBackbone.from_pretrained(tmp_path / "ckpt", dtype=torch.float32)
    assert re.model_type == kind
    assert re.special_token_ids == bb.special_token_ids
    assert len(re.tokenizer) == len(bb.tokenizer)
    assert re.model.get_input_embeddings().weight.shape == bb.model.get_input_embeddings().weight.shape
    assert not any(p.requires_grad for p in re.visual.parameters())
    re.eval()
    with torch.no_grad():
        got = re(batch)
    torch.testing.assert_close(got.hidden, ref.hidden)
    torch.testing.assert_close(got.image_feature, ref.image_feature)
    torch.testing.assert_close(got.aux_loss, ref.aux_loss)


def test_decode_fallback_matches_forward(kind):
    bb = tiny_qwen_vl(kind)
    batch = make_batch()
    with torch.no_grad():
        ref = bb(batch)
    out, ok = bb.decode(batch, max_new_tokens=6)
    assert ok is False  # an untrained model does not emit the four tokens
    assert bb.last_generated.shape[0] == 2
    assert out.aux_loss is None
    torch.testing.assert_close(out.hidden, ref.hidden, atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(out.image_feature, ref.image_feature)


def _forcing(sequence):
    def processor(step, logits):
        forced = torch.full_like(logits, -1e9)
        forced[:, sequence[min(step, len(sequence) - 1)]] = 0.0
        return forced
    return processor


def test_decode_generated_states_match_teacher_forcing(kind):
    bb = tiny_qwen_vl(kind)
    batch = make_batch(B=3)
    four = [bb.special_token_ids[t] for t in TOKENS]
    with torch.no_grad():
        ref = bb(batch)
    out, ok = bb.decode(batch, max_new_tokens=8, logits_processor=_forcing(four + [bb.im_end_id]))
    assert ok is True
    assert bb.last_generated[0, :4].tolist() == four
    torch.testing.assert_close(out.hidden, ref.hidden, atol=1e-5, rtol=1e-4)
    # with two free-text tokens first (deeper KV-cache steps, positions from the rope deltas)
    x, y = bb.tokenizer("ok", add_special_tokens=False).input_ids
    out2, ok2 = bb.decode(batch, max_new_tokens=10, logits_processor=_forcing([x, y] + four + [bb.im_end_id]))
    assert ok2 is True
    with torch.no_grad():
        h_tf = bb._teacher_forced(batch, "ok" + ANSWER, want_loss=False)[0]
    torch.testing.assert_close(out2.hidden, h_tf, atol=1e-5, rtol=1e-4)
    assert (out2.hidden - ref.hidden).abs().max() > 1e-4  # the free text matters


def test_processor_call_matches_encode(kind):
    """The real Qwen processor's __call__ expands the image pad like encode() does. (Its
    constructor needs torchvision for the video processor; __new__ sidesteps that here.)"""
    from transformers import Qwen2_5_VLProcessor, Qwen3VLProcessor

    bb = tiny_qwen_vl(kind)
    batch = make_batch()
    P = Qwen2_5_VLProcessor if kind == "qwen2_5_vl" else Qwen3VLProcessor
    proc = P.__new__(P)
    proc.tokenizer, proc.image_processor, proc.video_processor, proc.chat_template = (
        bb.tokenizer, bb.image_processor, None, None)
    proc.image_token, proc.video_token = "<|image_pad|>", "<|video_pad|>"
    proc.image_token_id = bb.image_pad_id
    proc.video_token_id = bb.tokenizer.convert_tokens_to_ids("<|video_pad|>")
    texts = [prompt_text(q, ANSWER) for q in batch["question"]]
    enc = proc(text=texts, images=_to_uint8_hwc(batch["image"]), return_tensors="pt", padding=True,
               padding_side="left", min_pixels=784, max_pixels=50176)
    mine = bb.encode(batch)
    for key in ("input_ids", "attention_mask", "pixel_values", "image_grid_thw"):
        assert torch.equal(mine[key], enc[key]), key
    assert texts[0].endswith(f"<|im_start|>assistant\n{ANSWER}{IM_END}\n")
    # a 1408² image becomes 224²: 16×16 patches of 14 px -> 64 merged tokens for Qwen2.5-VL
    big = bb.image_processor(images=_to_uint8_hwc(torch.rand(1, 3, 1408, 1408)), min_pixels=784,
                             max_pixels=50176, return_tensors="pt")
    side = 16 if kind == "qwen2_5_vl" else 14
    assert big["image_grid_thw"].tolist() == [[1, side, side]]


def test_from_pretrained_errors(tmp_path):
    with pytest.raises(EgomanError, match="not found"):
        QwenVLBackbone.from_pretrained(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(EgomanError, match="config.json"):
        QwenVLBackbone.from_pretrained(tmp_path / "empty")
    (tmp_path / "llama").mkdir()
    (tmp_path / "llama" / "config.json").write_text(json.dumps({"model_type": "llama"}))
    with pytest.raises(EgomanError, match="unsupported"):
        QwenVLBackbone.from_pretrained(tmp_path / "llama")
    with pytest.raises(EgomanError, match="unsupported"):
        tiny_qwen_vl("llava")


def test_bad_batch_is_a_clear_error():
    bb = tiny_qwen_vl("qwen2_5_vl")
    batch = make_batch()
    with pytest.raises(EgomanError, match="past_motion"):
        bb(dict(batch, question=["no past tokens here", "nor here"]))
    with pytest.raises(EgomanError, match="past"):
        bb(dict(batch, past=torch.zeros(2, 4, 18)))
