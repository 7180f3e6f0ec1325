"""The page's messages to the server, checked before anything acts on them.

Each is one JSON object under :data:`MAX_BYTES` with a ``type`` and the ``stage`` it
belongs to (and ``t``, the step, for moves): a message for another stage or step is out of
order or a replay and is refused. :func:`parse` returns the checked message or raises
:class:`Refused` with a reason that names no participant data.
"""

from __future__ import annotations

import json

from .robots import HUMAN_ACTIONS

__all__ = ["Refused", "parse", "MAX_BYTES", "check_answers"]

MAX_BYTES = 4096

_FIELDS = {
    "hello": {"type", "stage"},
    "consent": {"type", "stage", "agree"},
    "demographics": {"type", "stage", "answers"},
    "move": {"type", "stage", "t", "action", "said"},
    "likert": {"type", "stage", "answers"},
    "open": {"type", "stage", "answers"},
}


class Refused(Exception):
    """A message the server refuses (``reason`` is safe to log)."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


def _int(name: str, v, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise Refused(f"bad {name}")
    return v


def _no_constant(name: str):
    raise Refused("bad number")  # NaN, Infinity


def parse(text) -> dict:
    if not isinstance(text, str):
        raise Refused("not a text frame")
    if len(text.encode("utf-8", "surrogatepass")) > MAX_BYTES:
        raise Refused("oversized message")
    try:
        msg = json.loads(text, parse_constant=_no_constant)
    except Refused:
        raise
    except (ValueError, RecursionError):
        raise Refused("malformed JSON") from None
    if not isinstance(msg, dict):
        raise Refused("not an object")
    kind = msg.get("type")
    if kind not in _FIELDS:
        raise Refused("unknown type")
    extra = set(msg) - _FIELDS[kind]
    if extra:
        raise Refused("unknown field")
    _int("stage", msg.get("stage"), 0, 10_000)
    if kind == "move":
        _int("t", msg.get("t"), 0, 1_000_000)
        if msg.get("action") not in HUMAN_ACTIONS:
            raise Refused("bad action")
        said = msg.get("said")
        if said is not None:
            _int("said", said, 0, 63)
    if kind == "consent" and msg.get("agree") is not True:
        raise Refused("consent not given")
    if kind in ("demographics", "likert", "open") and not isinstance(msg.get("answers"), dict):
        raise Refused("bad answers")
    return msg


def check_answers(kind: str, answers: dict, *, items=(), scale: int = 7, n_open: int = 0,
                  demographics=()) -> dict:
    """The answers of a questionnaire page, complete and in range (else :class:`Refused`)."""
    if kind == "likert":
        want = {it.id for it in items}
        if set(answers) != want:
            raise Refused("incomplete questionnaire")
        return {k: _int("answer", v, 1, scale) for k, v in answers.items()}
    if kind == "open":
        want = {str(i) for i in range(n_open)}
        if set(answers) != want:
            raise Refused("incomplete questionnaire")
        out = {}
        for k, v in answers.items():
            if not isinstance(v, str) or len(v) > 1000:
                raise Refused("bad answer")
            out[k] = v
        return out
    want = {d[0] for d in demographics}
    if set(answers) != want:
        raise Refused("incomplete questionnaire")
    out = {}
    for key, _q, typ in demographics:
        v = answers[key]
        if typ == "integer":
            out[key] = _int("answer", v, 0, 130)
        elif typ == "yes/no":
            if v not in ("yes", "no"):
                raise Refused("bad answer")
            out[key] = v
        else:
            if not isinstance(v, str) or len(v) > 100:
                raise Refused("bad answer")
            out[key] = v
    return out
