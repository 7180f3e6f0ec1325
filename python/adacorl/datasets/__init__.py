"""Loaders of real human data that someone else collected.

* :mod:`adacorl.datasets.overcooked` -- the 2019 Overcooked-AI human-human games (Carroll et
  al., NeurIPS 2019): one trace per player and game, per kitchen layout, with the player's
  next subtask as labels and a task-order specification (PS1) of the kitchen. pandas (the
  ``data`` extra) is imported only when a source file is read.
"""

from __future__ import annotations

from . import overcooked

__all__ = ["overcooked"]
