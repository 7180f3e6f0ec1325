"""Accepted specification suggestions written into a spec file (the format of
:mod:`adacorl.amm.spec_files`, read back by ``adacorl learn --specs FILE``).

:func:`add_specs` appends PS1 / PS3 entries to the file's ``specs:`` list, keeping what it
holds (its ``latent:`` names are used for the new entries too), and writes the file
atomically; a file that does not exist yet is created. The result is read back with
:func:`adacorl.amm.spec_files.read_spec_file`, so a file it writes is one ``learn`` reads.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

from ..._io import atomic_write_text
from ...errors import InvalidConfigError
from ..spec_files import _load, read_spec_file
from ..specs import PS1, PS3

__all__ = ["add_specs", "spec_entry"]


def spec_entry(spec, names: Sequence[str] | None = None) -> dict[str, Any]:
    """A PS1 / PS3 as a spec-file entry (latent states by name where ``names`` are given)."""
    n = (lambda i: names[i]) if names else (lambda i: int(i))
    if isinstance(spec, PS1):
        return {"PS1": {"i": n(spec.i), "targets": [n(j) for j in spec.targets],
                        "eps": float(spec.eps)}}
    if isinstance(spec, PS3):
        return {"PS3": {"i": n(spec.i), "t": float(spec.t)}}
    raise InvalidConfigError(f"specs: only PS1 and PS3 statements can be added, got {spec!r}")


def add_specs(path: str | Path, specs: Sequence[Any]) -> Path:
    """Append ``specs`` to the spec file ``path`` (module doc); returns the path."""
    p = Path(path)
    doc: Any = _load(p) if p.exists() else {}
    if isinstance(doc, list):
        doc = {"specs": doc}
    if doc is None:
        doc = {}
    if not isinstance(doc, dict):
        raise InvalidConfigError(f"{p.name}: expected a mapping with 'specs', got "
                                 f"{type(doc).__name__}")
    names = doc.get("latent") or None
    entries = list(doc.get("specs") or [])
    entries.extend(spec_entry(s, names) for s in specs)
    doc["specs"] = entries
    if p.suffix.lower() == ".json":
        text = json.dumps(doc, indent=2) + "\n"
    else:
        import yaml

        text = yaml.safe_dump(doc, sort_keys=False)
    atomic_write_text(p, text, name="specs")
    read_spec_file(p)  # what was written reads back
    return p
