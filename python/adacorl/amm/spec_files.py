"""High-level inputs from a file (YAML or JSON): the PS1-PS4 specifications of thesis
Sec. 4.6 and any low-level constraints, for ``adacorl learn --specs FILE``.

The file holds a mapping (or just the list of specs)::

    latent: [pantry, cook, wrap]       # optional: names usable in place of indices
    specs:
      - PS1: {i: pantry, targets: [wrap]}        # no transition pantry -> wrap
      - PS2: {i: cook, j: pantry, k: wrap}       # cook -> pantry as likely as cook -> wrap
      - PS3: {i: cook, t: 5}                     # at least 5 steps in cook
      - PS4: {depends_on: [x]}                   # T_x depends on x only
    constraints:                       # optional: ConstraintSet.to_dict() entries
      ...

Errors name the file, the entry and the field.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

from ..errors import InvalidConfigError
from .constraints import ConstraintSet
from .specs import PS1, PS2, PS3, PS4

__all__ = ["read_spec_file", "read_spec_document"]

_KINDS = {"PS1": (PS1, {"i", "targets", "eps", "s", "a"}),
          "PS2": (PS2, {"i", "j", "k", "s", "a"}),
          "PS3": (PS3, {"i", "t", "s", "a"}),
          "PS4": (PS4, {"depends_on"})}
_LATENT_FIELDS = ("i", "j", "k")


def _load(path: Path) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidConfigError(f"specs: cannot read {str(path)!r} ({exc})") from None
    try:
        if path.suffix.lower() == ".json":
            return json.loads(text)
        import yaml

        return yaml.safe_load(text)
    except Exception as exc:  # noqa: BLE001 - yaml and json raise many classes
        raise InvalidConfigError(f"{path.name}: not valid "
                                 f"{'JSON' if path.suffix.lower() == '.json' else 'YAML'} "
                                 f"({' '.join(str(exc).split())})") from None


def _latent(where: str, v: Any, names: Sequence[str]) -> Any:
    if isinstance(v, str):
        if v not in names:
            raise InvalidConfigError(f"{where}: unknown latent state {v!r}"
                                     + (f"; known: {list(names)}" if names else
                                        " (give the names under 'latent:')"))
        return names.index(v)
    return v


def read_spec_file(path: str | Path, *, n_latent: int | None = None) -> list:
    """The specs (PS1-PS4) and constraints of ``path`` as a list a learner accepts as
    ``constraints=`` (``n_latent``: see :func:`read_spec_document`)."""
    return read_spec_document(path, n_latent=n_latent)[0]


def read_spec_document(path: str | Path, *, n_latent: int | None = None
                       ) -> tuple[list, list[str]]:
    """``(specs, latent names)`` of the file ``path`` (names: ``[]`` when it gives none).
    With ``n_latent`` (the K to be fitted) a file naming another number of latent states,
    or a spec on a latent state ``>= n_latent``, is refused here, naming both."""
    p = Path(path)
    doc = _load(p)
    if isinstance(doc, list):
        doc = {"specs": doc}
    if not isinstance(doc, dict):
        raise InvalidConfigError(f"{p.name}: expected a mapping with 'specs' (and optionally "
                                 f"'latent', 'constraints') or a list of specs, got "
                                 f"{type(doc).__name__}")
    unknown = sorted(set(doc) - {"latent", "specs", "constraints"})
    if unknown:
        raise InvalidConfigError(f"{p.name}: unknown key(s) {unknown}; expected latent, specs, "
                                 "constraints")
    names = doc.get("latent") or []
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names) or len(
            set(names)) != len(names):
        raise InvalidConfigError(f"{p.name}: latent: expected a list of distinct names")
    if n_latent is not None and names and len(names) != n_latent:
        raise InvalidConfigError(f"{p.name}: latent: names {len(names)} latent states "
                                 f"({', '.join(names)}) but the model has latent = {n_latent} "
                                 "(--latent); give one name per latent state")
    out: list = []
    specs = doc.get("specs") or []
    if not isinstance(specs, list):
        raise InvalidConfigError(f"{p.name}: specs: expected a list")
    for n, entry in enumerate(specs):
        where = f"{p.name}: specs[{n}]"
        if not isinstance(entry, dict) or len(entry) != 1:
            raise InvalidConfigError(f"{where}: expected one of {{PS1: ...}}, {{PS2: ...}}, "
                                     f"{{PS3: ...}}, {{PS4: ...}}, got {entry!r}")
        (kind, fields), = entry.items()
        if kind not in _KINDS:
            raise InvalidConfigError(f"{where}: unknown specification {kind!r}; expected "
                                     f"{sorted(_KINDS)}")
        cls, allowed = _KINDS[kind]
        if not isinstance(fields, dict):
            raise InvalidConfigError(f"{where}.{kind}: expected a mapping of fields")
        bad = sorted(set(fields) - allowed)
        if bad:
            raise InvalidConfigError(f"{where}.{kind}: unknown field(s) {bad}; expected "
                                     f"{sorted(allowed)}")
        kw = dict(fields)
        for f in _LATENT_FIELDS:
            if f in kw:
                kw[f] = _latent(f"{where}.{kind}.{f}", kw[f], names)
        if "targets" in kw:
            if not isinstance(kw["targets"], list):
                raise InvalidConfigError(f"{where}.{kind}.targets: expected a list")
            kw["targets"] = tuple(_latent(f"{where}.{kind}.targets", t, names)
                                  for t in kw["targets"])
        if "depends_on" in kw and isinstance(kw["depends_on"], list):
            kw["depends_on"] = tuple(kw["depends_on"])
        try:
            out.append(cls(**kw))
        except TypeError as exc:
            raise InvalidConfigError(f"{where}.{kind}: {exc}") from None
        except InvalidConfigError as exc:
            raise InvalidConfigError(f"{where}: {exc}") from None
    if doc.get("constraints"):
        try:
            out.extend(ConstraintSet.from_dict(doc["constraints"]))
        except InvalidConfigError as exc:
            raise InvalidConfigError(f"{p.name}: constraints: {exc}") from None
    if not out:
        raise InvalidConfigError(f"{p.name}: holds no specification or constraint")
    if n_latent is not None:
        for n, spec in enumerate(out):
            try:
                spec.constraints(n_latent) if hasattr(spec, "constraints") else None
            except InvalidConfigError as exc:
                raise InvalidConfigError(f"{p.name}: specs[{n}]: {exc} (latent = {n_latent}, "
                                         "--latent)") from None
    return out, list(names)
