"""Qwen2.5-VL / Qwen3-VL as EgoMAN's reasoning backbone (egoman-format.md §2.1), through transformers.

`QwenVLBackbone` implements `reasoning.ReasoningBackbone`:

* the nine EgoMAN special tokens are added to the tokenizer in the official order (tokens already
  present are skipped, so a saved checkpoint reloads with the same ids) and the embeddings are
  resized with `mean_resizing=False`, as `reason_pretrain.py` does;
* the prompt is built here (no chat-template file): system "You are a helpful assistant.", user
  "Given the history visual: <|vision_start|><|image_pad|>×N<|vision_end|>\\n " + question,
  assistant "<ACT><START><CONTACT><END>", each turn `<|im_start|>{role}\\n{content}<|im_end|>\\n`;
  images are resized by the Qwen image processor with min_pixels=784, max_pixels=50176 (a 1408²
  image becomes 224²: 64 merged visual tokens for Qwen2.5-VL's 14-px patches);
* the five `<past_motion>` token embeddings are replaced, in order, by
  `reasoning.PastMotionEncoder(hidden_dim)(batch["past"])`;
* `forward` (teacher forcing) returns the last-layer states at the positions PRECEDING
  <ACT> <START> <CONTACT> <END> (the states whose logits produce them) and the language-model
  cross-entropy on the answer tokens plus the closing <|im_end|> (system/user turns, the
  assistant header and the trailing "\\n" are not supervised);
* `decode` generates greedily (own loop with the KV cache) and takes the states that produced the
  four tokens; where a sample does not generate all four, it teacher-forces them (flag False).

The image feature (`BackboneOutput.image_feature`, for the motion expert's context token) is
`batch["image_feature"]` when the batch carries one (e.g. DINOv3 1024-d; pass
`image_feature_dim` then), else the MEAN OVER THE IMAGE'S VISUAL TOKENS OF THE VISION TOWER'S
OUTPUT AFTER THE MERGER (width = vision_config.out_hidden_size = the LLM width), captured with a
forward hook on `model.visual` during the LLM forward (no second vision pass).

Inputs are prepared with the tokenizer and the image processor: one `<|image_pad|>` per sample is
expanded to `image_grid_thw.prod() // merge_size**2` pads, exactly what Qwen2_5_VLProcessor /
Qwen3VLProcessor.__call__ do in transformers 4.57. When a full processor object is given (its
video processor needs torchvision), its own __call__ is used; from_pretrained never builds one.

Tiny randomly initialised models for tests are in tests/predictor/tiny_qwen.py.

Workarounds for transformers 4.57.6 behaviour:
* Qwen3VLModel.forward refuses input_ids together with inputs_embeds, and without input_ids both
  models' forward computes text-only RoPE positions. So the multimodal RoPE positions are computed
  here with `get_rope_index(input_ids, image_grid_thw, attention_mask)` and passed as
  position_ids, and only inputs_embeds goes in; the models then find the image pads by comparing
  inputs_embeds with the `<|image_pad|>` embedding (they stay untouched) and still merge the
  vision features (and Qwen3-VL's deepstack features) there.
* position_ids are always passed explicitly (prefill and decode steps), so the models' cached
  `rope_deltas` attribute (stateful across calls) is never relied on.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from egoman_robot.egoman.format import ANSWER, PAST_FRAMES, PAST_TOKEN, POSE_DIM, TRAJECTORY_TOKENS
from egoman_robot.errors import EgomanError
from egoman_robot.predictor.reasoning import (
    SPECIAL_TOKENS,
    BackboneModule,
    BackboneOutput,
    PastMotionEncoder,
)

SYSTEM_PROMPT = "You are a helpful assistant."
IMAGE_PAD, VISION_START, VISION_END = "<|image_pad|>", "<|vision_start|>", "<|vision_end|>"
IM_START, IM_END, ENDOFTEXT = "<|im_start|>", "<|im_end|>", "<|endoftext|>"
MIN_PIXELS, MAX_PIXELS = 784, 50176  # infer_batch_aria_examples.py L132-147
ASSISTANT_HEADER = f"{IM_START}assistant\n"
PAST_ENCODER_FILE = "egoman_past_motion_encoder.safetensors"
SETTINGS_FILE = "egoman_qwen_vl.json"
SUPPORTED = ("qwen2_5_vl", "qwen3_vl")


def prompt_text(question: str, answer: str | None = None) -> str:
    """The official chat text for one sample with ONE <|image_pad|> (expanded later).

    answer=None ends the text with the assistant header (generation prompt); otherwise the
    assistant turn is `answer<|im_end|>\\n`.
    """
    user = f"Given the history visual: {VISION_START}{IMAGE_PAD}{VISION_END}\n {question}"
    text = (f"{IM_START}system\n{SYSTEM_PROMPT}{IM_END}\n{IM_START}user\n{user}{IM_END}\n{ASSISTANT_HEADER}")
    if answer is not None:
        text += f"{answer}{IM_END}\n"
    return text


def _model_class(model_type: str | None):
    if model_type == "qwen2_5_vl":
        from transformers import Qwen2_5_VLForConditionalGeneration
        return Qwen2_5_VLForConditionalGeneration
    if model_type == "qwen3_vl":
        from transformers import Qwen3VLForConditionalGeneration
        return Qwen3VLForConditionalGeneration
    raise EgomanError(f"unsupported Qwen-VL model type {model_type!r}: expected one of {', '.join(SUPPORTED)}")


def _to_uint8_hwc(images: Tensor) -> list[np.ndarray]:
    """(B, 3, H, W) float in [0, 1] -> B uint8 (H, W, 3) arrays, as the image processor takes them."""
    if not torch.is_tensor(images) or images.ndim != 4 or images.shape[1] != 3:
        raise EgomanError(f"batch['image'] must be a (B, 3, H, W) tensor, got {getattr(images, 'shape', type(images))}")
    u8 = (images.detach().float().clamp(0, 1) * 255).round().to(torch.uint8).permute(0, 2, 3, 1).cpu().numpy()
    return [np.ascontiguousarray(x) for x in u8]


class QwenVLBackbone(BackboneModule):
    """A Qwen2.5-VL / Qwen3-VL ForConditionalGeneration model as a `ReasoningBackbone`.

    `processor` is a transformers Qwen-VL processor (or anything with .tokenizer and
    .image_processor); `tokenizer` + `image_processor` may be given instead.
    """

    def __init__(self, model: nn.Module, processor: Any = None, *, tokenizer: Any = None,
                 image_processor: Any = None, freeze_vision: bool = True, image_feature_dim: int | None = None,
                 min_pixels: int = MIN_PIXELS, max_pixels: int = MAX_PIXELS) -> None:
        super().__init__()
        model_type = getattr(model.config, "model_type", None)
        if model_type not in SUPPORTED:
            raise EgomanError(f"unsupported Qwen-VL model type {model_type!r}: expected one of {', '.join(SUPPORTED)}")
        self.model_type = model_type
        # transformers objects picked by model type: typed Any, their attributes depend on the class
        self.processor: Any = processor if _is_full_processor(processor) else None
        self.tokenizer: Any = tokenizer if tokenizer is not None else getattr(processor, "tokenizer", None)
        self.image_processor: Any = (image_processor if image_processor is not None
                                     else getattr(processor, "image_processor", None))
        if self.tokenizer is None or self.image_processor is None:
            raise EgomanError("QwenVLBackbone needs a processor, or a tokenizer and an image processor")
        self.model: Any = model
        self.min_pixels, self.max_pixels = int(min_pixels), int(max_pixels)
        self.freeze_vision = bool(freeze_vision)

        self.special_token_ids = self._add_special_tokens()
        tok = self.tokenizer
        self.token_ids = tuple(self.special_token_ids[t] for t in TRAJECTORY_TOKENS)
        self.past_token_id = self.special_token_ids[PAST_TOKEN]
        self.im_end_id = tok.convert_tokens_to_ids(IM_END)
        self.image_pad_id = tok.convert_tokens_to_ids(IMAGE_PAD)
        cfg: Any = model.config  # the model's transformers config
        if cfg.image_token_id != self.image_pad_id:
            raise EgomanError(f"config image_token_id {cfg.image_token_id} != tokenizer id of {IMAGE_PAD} "
                              f"{self.image_pad_id}")
        self.eos_ids = {i for i in (self.im_end_id, tok.convert_tokens_to_ids(ENDOFTEXT), tok.eos_token_id)
                        if isinstance(i, int) and i >= 0 and i != tok.unk_token_id}
        pad = tok.pad_token_id
        self.pad_id = pad if pad is not None else tok.convert_tokens_to_ids(ENDOFTEXT)
        self.header_len = len(tok(ASSISTANT_HEADER, add_special_tokens=False).input_ids)

        text_cfg = cfg.get_text_config()
        self.hidden_dim = int(text_cfg.hidden_size)
        self.merge_size = int(cfg.vision_config.spatial_merge_size)
        self.image_dim = int(image_feature_dim) if image_feature_dim is not None else int(cfg.vision_config.out_hidden_size)
        self._vision_feature_dim = int(cfg.vision_config.out_hidden_size)
        self.past_encoder = PastMotionEncoder(self.hidden_dim)
        if freeze_vision:
            for p in self.visual.parameters():
                p.requires_grad_(False)
        self._captured: list[Tensor] = []
        self.visual.register_forward_hook(self._capture_visual)
        self.last_generated: Tensor | None = None  # ids generated by the latest decode()

    # ------------------------------------------------------------ construction

    @classmethod
    def from_pretrained(cls, path: str | Path, freeze_vision: bool = True, dtype: Any = "auto",
                        **kwargs: Any) -> QwenVLBackbone:
        """Model + tokenizer + image processor (+ our past-motion encoder if saved) from a LOCAL folder."""
        from transformers import AutoConfig, AutoImageProcessor, AutoTokenizer

        p = Path(path)
        if not p.is_dir():
            raise EgomanError(f"Qwen-VL checkpoint folder not found: {p}")
        if not (p / "config.json").is_file():
            raise EgomanError(f"not a transformers checkpoint (no config.json): {p}")
        try:
            config = AutoConfig.from_pretrained(p, local_files_only=True)
        except (ValueError, KeyError, OSError) as e:
            raise EgomanError(f"cannot read the model config in {p}: {str(e).splitlines()[0]}") from None
        model_cls = _model_class(getattr(config, "model_type", None))
        settings = {}
        if (p / SETTINGS_FILE).is_file():
            settings = json.loads((p / SETTINGS_FILE).read_text())
        settings.update(kwargs)
        model = model_cls.from_pretrained(p, local_files_only=True, dtype=dtype)
        tokenizer = AutoTokenizer.from_pretrained(p, local_files_only=True)
        # Always the slow (PIL) image processor and our own input assembly (verified equal to the
        # processors' __call__): the fast one, picked when torchvision is installed, gives pixel
        # values ~1e-4 apart, so a checkpoint would not reproduce across environments.
        image_processor = AutoImageProcessor.from_pretrained(p, local_files_only=True, use_fast=False)
        processor = None
        backbone = cls(model, processor, tokenizer=tokenizer, image_processor=image_processor,
                       freeze_vision=freeze_vision, **settings)
        enc = p / PAST_ENCODER_FILE
        if enc.is_file():
            from safetensors.torch import load_file
            backbone.past_encoder.load_state_dict(load_file(str(enc)))
        return backbone

    def save_pretrained(self, path: str | Path) -> None:
        """Model, tokenizer, image processor, the past-motion encoder and our settings."""
        from safetensors.torch import save_file

        p = Path(path)
        p.mkdir(parents=True, exist_ok=True)
        self.model.save_pretrained(p)
        if self.processor is not None:
            self.processor.save_pretrained(p)
        else:
            self.tokenizer.save_pretrained(p)
            self.image_processor.save_pretrained(p)
        save_file({k: v.detach().cpu().contiguous() for k, v in self.past_encoder.state_dict().items()},
                  str(p / PAST_ENCODER_FILE))
        settings = {"min_pixels": self.min_pixels, "max_pixels": self.max_pixels}
        if self.image_dim != self._vision_feature_dim:
            settings["image_feature_dim"] = self.image_dim
        (p / SETTINGS_FILE).write_text(json.dumps(settings, indent=1))

    def _add_special_tokens(self) -> dict[str, int]:
        tok = self.tokenizer
        vocab = tok.get_vocab()
        missing = [t for t in SPECIAL_TOKENS if t not in vocab]
        if missing:
            tok.add_special_tokens({"additional_special_tokens": missing}, replace_additional_special_tokens=False)
        rows = self.model.get_input_embeddings().weight.shape[0]
        if missing or rows < len(tok):
            self.model.resize_token_embeddings(len(tok), mean_resizing=False)
        return {t: tok.convert_tokens_to_ids(t) for t in SPECIAL_TOKENS}

    # ------------------------------------------------------------ parts

    @property
    def inner(self) -> Any:
        """The Qwen2_5_VLModel / Qwen3VLModel (visual + language_model), an nn.Module."""
        return self.model.model

    @property
    def visual(self) -> nn.Module:
        return self.inner.visual

    @property
    def lm_head(self) -> nn.Module:
        return self.model.lm_head

    def _capture_visual(self, module: nn.Module, args: Any, output: Any) -> None:
        self._captured.append(output[0] if isinstance(output, (tuple, list)) else output)

    # ------------------------------------------------------------ inputs

    def encode(self, batch: Mapping[str, Any], answer: str | None = ANSWER + IM_END + "\n") -> dict[str, Tensor]:
        """Tokens (left-padded), attention mask, pixel values, image grid for a batch.

        `answer` is appended after the assistant header verbatim (None: generation prompt).
        """
        questions = list(batch["question"])
        images = _to_uint8_hwc(batch["image"])
        if len(questions) != len(images):
            raise EgomanError(f"{len(questions)} questions for {len(images)} images")
        for q in questions:
            if q.count(PAST_TOKEN) != PAST_FRAMES:
                raise EgomanError(f"the question must hold {PAST_FRAMES} {PAST_TOKEN} tokens: {q!r}")
        texts = [prompt_text(q) + (answer or "") for q in questions]
        if self.processor is not None:
            enc = self.processor(text=texts, images=images, return_tensors="pt", padding=True,
                                 padding_side="left", min_pixels=self.min_pixels, max_pixels=self.max_pixels)
            out = {k: enc[k] for k in ("input_ids", "attention_mask", "pixel_values", "image_grid_thw")}
        else:
            vis = self.image_processor(images=images, min_pixels=self.min_pixels, max_pixels=self.max_pixels,
                                       return_tensors="pt")
            grid = vis["image_grid_thw"]
            counts = (grid.prod(-1) // self.merge_size ** 2).tolist()
            texts = [t.replace(IMAGE_PAD, IMAGE_PAD * int(n), 1) for t, n in zip(texts, counts)]
            old_side = self.tokenizer.padding_side
            try:
                self.tokenizer.padding_side = "left"
                enc = self.tokenizer(texts, padding=True, return_tensors="pt", add_special_tokens=False)
            finally:
                self.tokenizer.padding_side = old_side
            out = {"input_ids": enc["input_ids"], "attention_mask": enc["attention_mask"],
                   "pixel_values": vis["pixel_values"], "image_grid_thw": grid}
        n_pad = (out["input_ids"] == self.image_pad_id).sum(1)
        expected = out["image_grid_thw"].prod(-1) // self.merge_size ** 2
        if not torch.equal(n_pad.cpu(), expected.cpu()):
            raise EgomanError(f"image pad count {n_pad.tolist()} != visual tokens {expected.tolist()}")
        dev = self.device
        return {k: v.to(dev) for k, v in out.items()}

    @property
    def device(self) -> torch.device:
        return self.model.get_input_embeddings().weight.device

    def _embeddings(self, input_ids: Tensor, past: Tensor) -> Tensor:
        """Token embeddings with the 5 <past_motion> rows replaced by the past-motion encoder's."""
        emb = self.model.get_input_embeddings()(input_ids)
        mask = input_ids == self.past_token_id
        if not bool((mask.sum(1) == PAST_FRAMES).all()):
            raise EgomanError(f"every sample needs {PAST_FRAMES} {PAST_TOKEN} tokens, got {mask.sum(1).tolist()}")
        past = torch.as_tensor(past, dtype=torch.float32, device=emb.device)
        if past.shape != (input_ids.shape[0], PAST_FRAMES, POSE_DIM):
            raise EgomanError(f"batch['past'] must be (B, {PAST_FRAMES}, {POSE_DIM}), got {tuple(past.shape)}")
        enc_dev = next(self.past_encoder.parameters())
        pe = self.past_encoder(past.to(enc_dev.device, enc_dev.dtype)).to(emb.device, emb.dtype)
        return emb.masked_scatter(mask[..., None].expand_as(emb), pe)  # row-major: sample, then frame

    def _rope(self, input_ids: Tensor, grid: Tensor, attention_mask: Tensor) -> tuple[Tensor, Tensor]:
        pos, deltas = self.inner.get_rope_index(input_ids=input_ids, image_grid_thw=grid, attention_mask=attention_mask)
        return pos, deltas

    def _image_feature(self, batch: Mapping[str, Any], grid: Tensor, ref: Tensor) -> Tensor:
        given = batch.get("image_feature") if hasattr(batch, "get") else None
        if given is not None:
            self._captured.clear()
            f = torch.as_tensor(given, device=ref.device).float()
            if f.ndim != 2 or f.shape != (ref.shape[0], self.image_dim):
                raise EgomanError(f"batch['image_feature'] must be (B, {self.image_dim}), got {tuple(f.shape)}")
            return f
        if self.image_dim != self._vision_feature_dim:
            raise EgomanError(f"this backbone expects precomputed image features of width {self.image_dim}")
        if not self._captured:
            raise EgomanError("the vision tower did not run")
        feats = self._captured[-1]
        self._captured.clear()
        sizes = (grid.prod(-1) // self.merge_size ** 2).tolist()
        return torch.stack([c.float().mean(0) for c in torch.split(feats, sizes)])

    def _prefill(self, enc: Mapping[str, Tensor], past: Tensor, use_cache: bool):
        ids, am, grid = enc["input_ids"], enc["attention_mask"], enc["image_grid_thw"]
        embeds = self._embeddings(ids, past)
        pos, deltas = self._rope(ids, grid, am)
        self._captured.clear()
        out = self.inner(inputs_embeds=embeds, attention_mask=am, position_ids=pos,
                         pixel_values=enc["pixel_values"], image_grid_thw=grid, use_cache=use_cache)
        return out, deltas

    # ------------------------------------------------------------ training path

    def _teacher_forced(self, batch: Mapping[str, Any], answer: str, want_loss: bool):
        enc = self.encode(batch, answer=answer)
        out, _ = self._prefill(enc, batch["past"], use_cache=False)
        hidden = out.last_hidden_state  # (B, L, D)
        ids, am = enc["input_ids"], enc["attention_mask"]
        B, L = ids.shape
        # The answer starts after the LAST assistant header; left padding puts every end at L.
        n_answer = len(self.tokenizer(answer, add_special_tokens=False).input_ids)
        start = L - n_answer
        pos = torch.empty(B, len(TRAJECTORY_TOKENS), dtype=torch.long, device=ids.device)
        for k, tid in enumerate(self.token_ids):
            hits = ids[:, start:] == tid
            if not bool(hits.any(1).all()):
                raise EgomanError(f"answer token {TRAJECTORY_TOKENS[k]} missing from the tokenized answer")
            pos[:, k] = start + hits.float().argmax(1) - 1
        rows = torch.arange(B, device=ids.device)[:, None]
        h = hidden[rows, pos]  # (B, 4, D)
        image_feature = self._image_feature(batch, enc["image_grid_thw"], h)
        aux = None
        if want_loss:
            # supervised targets: the answer tokens and the closing <|im_end|> (not the trailing "\n")
            tgt_mask = torch.zeros_like(ids, dtype=torch.bool)
            tgt_mask[:, start:] = True
            tgt_mask &= am.bool()
            last_end = torch.where(ids == self.im_end_id, torch.arange(L, device=ids.device), -1).max(1).values
            tgt_mask &= torch.arange(L, device=ids.device)[None] <= last_end[:, None]
            b, t = tgt_mask.nonzero(as_tuple=True)
            logits = self.lm_head(hidden[b, t - 1]).float()
            aux = F.cross_entropy(logits, ids[b, t])
        return h.float(), image_feature, aux, pos, ids

    def forward(self, batch: Mapping[str, Any]) -> BackboneOutput:
        """Teacher forcing on the full answer: states preceding the 4 tokens, image feature, answer CE."""
        h, image_feature, aux, _, _ = self._teacher_forced(batch, ANSWER + IM_END + "\n", want_loss=True)
        return BackboneOutput(hidden=h, image_feature=image_feature, aux_loss=aux)

    def token_positions(self, batch: Mapping[str, Any]) -> tuple[Tensor, Tensor]:
        """(positions (B, 4) of the states forward() returns, input_ids (B, L)) - for checks."""
        with torch.no_grad():
            _, _, _, pos, ids = self._teacher_forced(batch, ANSWER + IM_END + "\n", want_loss=False)
        return pos, ids

    # ------------------------------------------------------------ inference path

    @torch.no_grad()
    def decode(self, batch: Mapping[str, Any], max_new_tokens: int = 16,
               logits_processor: Callable[[int, Tensor], Tensor] | None = None) -> tuple[BackboneOutput, bool]:
        """Greedy generation after the prompt; the states that produced <ACT> <START> <CONTACT> <END>.

        Samples that do not generate all four within max_new_tokens get teacher-forced states
        (prompt + the four tokens); the flag is True only if every sample generated all four.
        `logits_processor(step, logits (B, V)) -> logits` may edit the scores (tests force tokens).
        """
        enc = self.encode(batch, answer=None)
        out, deltas = self._prefill(enc, batch["past"], use_cache=True)
        image_feature = self._image_feature(batch, enc["image_grid_thw"], enc["input_ids"])
        cache = out.past_key_values
        am = enc["attention_mask"]
        B = am.shape[0]
        h = out.last_hidden_state[:, -1]  # left padding: the last position is every sample's last token
        states, generated = [], []
        done = torch.zeros(B, dtype=torch.bool, device=am.device)
        found = torch.zeros(B, len(TRAJECTORY_TOKENS), dtype=torch.bool, device=am.device)
        token_ids = torch.tensor(self.token_ids, device=am.device)
        embed = self.model.get_input_embeddings()
        for step in range(max_new_tokens):
            logits = self.lm_head(h).float()
            if logits_processor is not None:
                logits = logits_processor(step, logits)
            nxt = logits.argmax(-1)
            nxt = torch.where(done, torch.full_like(nxt, self.pad_id), nxt)
            states.append(h)
            generated.append(nxt)
            found |= (nxt[:, None] == token_ids[None]) & ~done[:, None]
            done |= torch.tensor([int(t) in self.eos_ids for t in nxt.tolist()], device=am.device)
            if bool((done | found.all(1)).all()) or step == max_new_tokens - 1:
                break
            am = torch.cat([am, (~done).long()[:, None]], 1)
            cache_pos = torch.tensor([am.shape[1] - 1], device=am.device)
            pos = (cache_pos + deltas.to(am.device)).view(1, B, 1).expand(3, B, 1)
            o = self.inner(inputs_embeds=embed(nxt)[:, None], attention_mask=am, position_ids=pos,
                           past_key_values=cache, cache_position=cache_pos, use_cache=True)
            cache, h = o.past_key_values, o.last_hidden_state[:, -1]
        gen = torch.stack(generated, 1)  # (B, T)
        hs = torch.stack(states, 1)  # (B, T, D)
        self.last_generated = gen
        D = hs.shape[-1]
        hidden = torch.zeros(B, len(TRAJECTORY_TOKENS), D, dtype=torch.float32, device=hs.device)
        ok = torch.zeros(B, dtype=torch.bool, device=hs.device)
        for b in range(B):
            row = gen[b].tolist()
            if all(t in row for t in self.token_ids):
                ok[b] = True
                for k, t in enumerate(self.token_ids):
                    hidden[b, k] = hs[b, row.index(t)].float()
        if not bool(ok.all()):
            h_tf, _, _, _, _ = self._teacher_forced(batch, ANSWER, want_loss=False)
            hidden[~ok] = h_tf[~ok]
        return BackboneOutput(hidden=hidden, image_feature=image_feature, aux_loss=None), bool(ok.all())


def _is_full_processor(processor: Any) -> bool:
    """A transformers ProcessorMixin whose __call__ expands image pads (not a tokenizer alone)."""
    if processor is None:
        return False
    try:
        from transformers.processing_utils import ProcessorMixin
    except ImportError:  # pragma: no cover
        return False
    return isinstance(processor, ProcessorMixin)
