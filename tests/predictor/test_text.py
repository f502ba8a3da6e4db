"""The text encoder's shipped table of intent embeddings."""

import subprocess
import sys

import numpy as np

from egoman_robot.compose.scene_prediction import task_intent_texts
from egoman_robot.predictor.text import EMBEDDING_TABLE, TEXT_DIM, TextEncoder, read_embedding_table


def test_the_shipped_table_is_the_model_on_every_task_intent():
    table = read_embedding_table(EMBEDDING_TABLE)
    texts = task_intent_texts()
    assert set(texts) <= set(table), f"run tools/embed_intents.py: missing {sorted(set(texts) - set(table))}"
    live = TextEncoder(table=None).encode(texts)
    assert live.shape == (len(texts), TEXT_DIM)
    assert np.allclose(np.stack([table[t] for t in texts]), live, atol=1e-5)
    assert np.allclose(np.linalg.norm(live, axis=1), 1.0, atol=1e-5)


def test_a_known_intent_is_embedded_without_the_text_model():
    code = ("import sys; from egoman_robot.predictor.text import TextEncoder; "
            "v = TextEncoder().encode(['open cabinet with right hand', 'open the fridge with left hand']); "
            "print(v.shape, 'sentence_transformers' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.split() == ["(2,", "384)", "False"]


def test_a_stale_or_broken_table_is_ignored(tmp_path):
    stale = tmp_path / "stale.npz"
    np.savez(stale, texts=np.array(["open drawer with right hand"]), vectors=np.ones((1, TEXT_DIM), np.float32),
             model_version=np.array("0.0.0-other"))
    assert read_embedding_table(stale) == {}
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"not a table")
    assert read_embedding_table(broken) == {}
    assert read_embedding_table(tmp_path / "missing.npz") == {}
    pickled = tmp_path / "pickled.npz"  # object arrays would need pickle: refused, not executed
    np.savez(pickled, texts=np.array([object()], dtype=object), vectors=np.ones((1, TEXT_DIM)),
             model_version=np.array("0.1.0"))
    assert read_embedding_table(pickled) == {}
