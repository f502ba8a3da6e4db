"""Tiny, randomly initialised Qwen2.5-VL / Qwen3-VL backbones for the tests: a byte-level
tokenizer built locally and models of a few hundred thousand parameters, float32.

pytest runs with --import-mode=importlib, where `tests` is no importable package, so
tests/predictor/conftest.py loads this file by path as the module `tiny_qwen`; the test
modules then `from tiny_qwen import ...`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch

from egoman_robot.errors import EgomanError
from egoman_robot.predictor.backbones.qwen_vl import (
    ENDOFTEXT,
    IM_END,
    IM_START,
    IMAGE_PAD,
    MAX_PIXELS,
    MIN_PIXELS,
    SUPPORTED,
    VISION_END,
    VISION_START,
    QwenVLBackbone,
)

# Qwen's own added tokens that the tiny tokenizer carries (the real vocabulary has more).
QWEN_SPECIAL = (ENDOFTEXT, IM_START, IM_END, "<|object_ref_start|>", "<|object_ref_end|>", "<|box_start|>",
                "<|box_end|>", "<|quad_start|>", "<|quad_end|>", VISION_START, VISION_END, "<|vision_pad|>",
                IMAGE_PAD, "<|video_pad|>")


def tiny_tokenizer(extra_text: Sequence[str] = ()):
    """A byte-level tokenizer (one token per byte, no merges) with Qwen's special tokens, built
    locally with `tokenizers` and wrapped in Qwen2TokenizerFast. Ids: 256 bytes, then QWEN_SPECIAL."""
    from tokenizers import AddedToken, Tokenizer, decoders, models
    from tokenizers.pre_tokenizers import ByteLevel
    from transformers import Qwen2TokenizerFast

    alphabet = sorted(ByteLevel.alphabet())
    tok = Tokenizer(models.BPE(vocab={c: i for i, c in enumerate(alphabet)}, merges=[]))
    tok.pre_tokenizer = ByteLevel(add_prefix_space=False)
    tok.decoder = decoders.ByteLevel()
    tok.add_special_tokens([AddedToken(s, special=True, normalized=False) for s in QWEN_SPECIAL])
    return Qwen2TokenizerFast(tokenizer_object=tok, eos_token=IM_END, pad_token=ENDOFTEXT, unk_token=None,
                              bos_token=None)


def tiny_qwen_vl(kind: str = "qwen2_5_vl", hidden_size: int = 64, layers: int = 2, heads: int = 4,
                 kv_heads: int = 2, intermediate_size: int = 128, vision_hidden: int = 32, vision_depth: int = 1,
                 seed: int = 0, freeze_vision: bool = True, **backbone_kwargs: Any) -> QwenVLBackbone:
    """A randomly initialised tiny Qwen2.5-VL or Qwen3-VL (float32, transformers' default attention) as a backbone.

    Qwen2.5-VL: 14-px patches, window attention (window 112, the one block full-attention);
    Qwen3-VL: 16-px patches, learned position embeddings (8×8 grid), deepstack after block 0.
    head_dim = hidden_size // heads must be 16 for the mrope sections used ([2,3,3] / [4,2,2]).
    """
    from transformers import Qwen2VLImageProcessor

    if kind not in SUPPORTED:
        raise EgomanError(f"unsupported Qwen-VL model type {kind!r}: expected one of {', '.join(SUPPORTED)}")
    head_dim = hidden_size // heads
    if head_dim != 16:
        raise EgomanError(f"tiny_qwen_vl needs hidden_size // heads == 16, got {head_dim}")
    tok = tiny_tokenizer()
    ids = {t: tok.convert_tokens_to_ids(t) for t in QWEN_SPECIAL}
    token_ids = {"image_token_id": ids[IMAGE_PAD], "video_token_id": ids["<|video_pad|>"],
                 "vision_start_token_id": ids[VISION_START], "vision_end_token_id": ids[VISION_END]}
    text = {"vocab_size": len(tok), "hidden_size": hidden_size, "intermediate_size": intermediate_size,
            "num_hidden_layers": layers, "num_attention_heads": heads, "num_key_value_heads": kv_heads,
            "max_position_embeddings": 4096, "rope_theta": 10000.0, "tie_word_embeddings": False,
            "bos_token_id": None, "eos_token_id": ids[IM_END], "pad_token_id": ids[ENDOFTEXT]}
    torch.manual_seed(seed)
    if kind == "qwen2_5_vl":
        from transformers import Qwen2_5_VLConfig, Qwen2_5_VLForConditionalGeneration
        text["rope_scaling"] = {"type": "mrope", "mrope_section": [2, 3, 3]}
        vision = {"depth": vision_depth, "hidden_size": vision_hidden, "intermediate_size": 2 * vision_hidden,
                  "num_heads": 2, "out_hidden_size": hidden_size, "patch_size": 14, "spatial_merge_size": 2,
                  "temporal_patch_size": 2, "window_size": 112, "fullatt_block_indexes": [vision_depth - 1],
                  "tokens_per_second": 2}
        config = Qwen2_5_VLConfig(text_config=text, vision_config=vision, tie_word_embeddings=False, **token_ids)
        model = Qwen2_5_VLForConditionalGeneration(config)
        image_processor = Qwen2VLImageProcessor(patch_size=14, merge_size=2, temporal_patch_size=2,
                                                min_pixels=MIN_PIXELS, max_pixels=MAX_PIXELS)
    else:
        from transformers import Qwen3VLConfig, Qwen3VLForConditionalGeneration
        text["head_dim"] = head_dim
        text["rope_scaling"] = {"rope_type": "default", "mrope_section": [4, 2, 2], "mrope_interleaved": True}
        vision = {"depth": vision_depth, "hidden_size": vision_hidden, "intermediate_size": 2 * vision_hidden,
                  "num_heads": 2, "out_hidden_size": hidden_size, "patch_size": 16, "spatial_merge_size": 2,
                  "temporal_patch_size": 2, "num_position_embeddings": 64, "deepstack_visual_indexes": [0]}
        config = Qwen3VLConfig(text_config=text, vision_config=vision, tie_word_embeddings=False, **token_ids)
        model = Qwen3VLForConditionalGeneration(config)
        image_processor = Qwen2VLImageProcessor(patch_size=16, merge_size=2, temporal_patch_size=2,
                                                image_mean=[0.5, 0.5, 0.5], image_std=[0.5, 0.5, 0.5],
                                                min_pixels=MIN_PIXELS, max_pixels=MAX_PIXELS)
    model.eval()
    return QwenVLBackbone(model, tokenizer=tok, image_processor=image_processor, freeze_vision=freeze_vision,
                          **backbone_kwargs)
