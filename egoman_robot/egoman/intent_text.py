"""The hand in an intent's text: finding it, adding it, stripping it (egoman-format.md §1.4, §1.5).

EgoMAN names the acting hand only in text. The model is conditioned on the intention with the
hand appended (" with right hand", " with both hands", joint_finetune_dataset.py L587-622); an
annotation's `intention` names no hand, and its act phrase starts with it ("right hand open
cabinet", step 5 L895). Two readings of a text exist: `acting_hands_from_text` (ours: whole
words, None when no hand is named) and `hands_of_phrase` (the official loaders': substrings,
both hands when neither or both are named).
"""

from __future__ import annotations

import re

_LEFT = re.compile(r"\bleft hands?\b")
_RIGHT = re.compile(r"\bright hands?\b")
_BOTH = re.compile(r"\bboth hands?\b")
_HAND_SUFFIX = re.compile(r"\s+with\s+(?:the\s+|his\s+|her\s+)?(?:left|right|both)\s+hands?\s*$", re.IGNORECASE)


def acting_hands_from_text(text: str) -> tuple[str, ...] | None:
    """Which hands an intent names ("... with left hand"); None if it does not say."""
    t = text.lower()
    left, right = bool(_LEFT.search(t)), bool(_RIGHT.search(t))
    if _BOTH.search(t) or (left and right):
        return ("left", "right")
    if left:
        return ("left",)
    if right:
        return ("right",)
    return None


def hands_of_phrase(phrase: str) -> tuple[str, ...]:
    """As the joint-finetune loader decides: left-only, right-only, else both (L587-622)."""
    p = phrase.lower()
    left, right = "left hand" in p, "right hand" in p
    if left and not right:
        return ("left",)
    if right and not left:
        return ("right",)
    return ("left", "right")


def with_hands(intent: str, hands: tuple[str, ...]) -> str:
    """The intent naming its hands as the loader appends them; one that names a hand is kept."""
    if acting_hands_from_text(intent) is not None:
        return intent
    return intent + (f" with {hands[0]} hand" if len(hands) == 1 else " with both hands")


def strip_hand(intent: str) -> str:
    """'open cabinet with right hand' -> 'open cabinet' (the official `intention` names no hand)."""
    return _HAND_SUFFIX.sub("", intent).strip()


def hand_word(hands: tuple[str, ...]) -> str:
    """The official phrase's hand: 'left', 'right' or 'both'."""
    return hands[0] if len(hands) == 1 else "both"


def action_phrase(intent: str, hands: tuple[str, ...]) -> str:
    """The official act phrase f'{hand} hand {verb} {object}', from an intent and its hands."""
    return f"{hand_word(hands)} hand {strip_hand(intent)}"
