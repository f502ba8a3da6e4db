"""Make assets/checkpoints/intent_embeddings.npz: the text model's embeddings of every built-in
task's intents, as the predictor receives them (naming the hand), so that predicting for them
needs no text model in the process.

    python tools/embed_intents.py [--out assets/checkpoints/intent_embeddings.npz]

Run again when a task's intents or the text model package change (a table made with another
package version is ignored: tests/predictor/test_text.py says so).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from egoman_robot.compose.scene_prediction import task_intent_texts
from egoman_robot.predictor.text import EMBEDDING_TABLE, write_embedding_table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=EMBEDDING_TABLE)
    args = parser.parse_args()
    if not args.out.parent.is_dir():  # before the model loads (seconds)
        parser.error(f"--out {args.out}: its folder does not exist")
    count = write_embedding_table(args.out, task_intent_texts())
    print(f"wrote {count} intent embeddings to {args.out}")


if __name__ == "__main__":
    main()
