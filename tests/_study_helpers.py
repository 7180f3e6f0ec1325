"""Shared by the study tests: a tiny study (small kitchen, short episodes, tiny steps) and
a scripted participant that plays a whole session over a websocket-like object."""

from __future__ import annotations

import json

TINY = {
    "study": {"name": "tiny", "task": "shared_workspace", "size": "tiny",
              "step_seconds": 0.05, "budget": 0.02, "max_steps": 4, "repetitions": 1,
              "K": 50},
    "training": {"max_steps": 2},
    "conditions": [{"name": "Silent"}, {"name": "Hand-crafted", "robot": "hand-crafted"}],
}


def tiny_toml(path, **study) -> str:
    import tomli_w

    d = {k: (dict(v) if isinstance(v, dict) else list(v)) for k, v in TINY.items()}
    d["study"].update(study)
    path.write_text(tomli_w.dumps(d))
    return str(path)


LIKERT = {f"Q{i}": (i % 7) + 1 for i in range(1, 10)}
DEMO = {"age": 30, "gender": "female", "robot_experience": "no"}
OPEN = {"0": "the second one talked", "1": "nothing", "2": ""}


def answer(msg: dict) -> dict | None:
    """The scripted participant's reply to a page (None: wait for the next message)."""
    if msg["type"] == "stage":
        k, s = msg["kind"], msg["stage"]
        if k == "consent":
            return {"type": "consent", "stage": s, "agree": True}
        if k == "demographics":
            return {"type": "demographics", "stage": s, "answers": DEMO}
        if k == "likert":
            return {"type": "likert", "stage": s, "answers": LIKERT}
        if k == "open":
            return {"type": "open", "stage": s, "answers": OPEN}
        return None
    if msg["type"] == "state":
        return {"type": "move", "stage": msg["stage"], "t": msg["t"], "action": "up",
                "said": None}
    return None


def play(ws, *, until_done: bool = True) -> list[dict]:
    """Play the session on ``ws`` (send_text/receive_text) to its last page."""
    seen = []
    ws.send_text(json.dumps({"type": "hello", "stage": 0}))
    while True:
        msg = json.loads(ws.receive_text())
        seen.append(msg)
        if msg["type"] == "stage" and msg["kind"] == "done":
            return seen
        reply = answer(msg)
        if reply is not None:
            ws.send_text(json.dumps(reply))
