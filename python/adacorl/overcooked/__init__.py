"""Overcooked-AI with a planning robot partner (issue: an Overcooked partner planning online
against a learned AMM of real humans, scored with behaviour-cloned human proxies).

* :mod:`.kitchen` -- the Rust kitchen and the 2019 games' states read into it;
* :mod:`.reference` -- the ``overcooked-ai`` package's simulator beside ours (the check);
* :mod:`.data` -- the games as kitchen states for behaviour cloning;
* :mod:`.agents` -- cloned chefs, the greedy chef and the planning robot;
* :mod:`.episode` -- one game of two chefs.
"""

from .agents import BCAgent, GreedyAgent, HumanModel, PlannerAgent
from .episode import GameLog, play
from .kitchen import LAYOUTS, Kitchen, check_layout

__all__ = ["Kitchen", "LAYOUTS", "check_layout", "BCAgent", "GreedyAgent", "HumanModel",
           "PlannerAgent", "GameLog", "play"]
