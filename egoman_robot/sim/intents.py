"""Which of several tasks an intent text asks for: one matcher for the task registry and for a
multi-object scene's targets."""

from __future__ import annotations

import re
from collections.abc import Mapping

# Words that tell no task apart: articles, the hand, and words every door task shares.
_STOP = {"the", "a", "an", "with", "hand", "hands", "left", "right", "both", "up", "door", "to", "of"}


def normalized(text: str) -> str:
    """Lower case, single spaces."""
    return " ".join(text.lower().split())


def content_words(text: str) -> set[str]:
    return set(re.findall(r"[a-z]+", text.lower())) - _STOP


def best_intent_match(intent: str, intents_by_name: Mapping[str, tuple[str, ...]]) -> str | None:
    """The name whose intents list `intent` (case and spacing ignored); else the one whose intents
    share the most content words with it; None for a tie or no shared word."""
    wanted = normalized(intent)
    for name, intents in intents_by_name.items():
        if wanted in (normalized(i) for i in intents):
            return name
    words = content_words(intent)
    scores = {name: max((len(words & content_words(i)) for i in intents), default=0)
              for name, intents in intents_by_name.items()}
    best = max(scores.values(), default=0)
    winners = [name for name, score in scores.items() if score == best]
    return winners[0] if best > 0 and len(winners) == 1 else None
