"""Reasoning backbones: `small` (a CPU model: CNN image tokens, MiniLM intent, past motion, a
transformer) and `qwen_vl` (Qwen2.5-VL / Qwen3-VL through transformers, from a local path)."""
