"""The world (thesis Sec. 5.6): simulated humans and closed-loop episodes in Rust.

The world is never the planner's model: the human acting in it is a :class:`SimHuman`
(the non-Markovian ground truth of Ch. 5, or any AMM), the robot plans on its own POMDP.
"""

from .humans import AmmHuman, IntentHuman, SimHuman
from .records import EpisodeRecord, load_records, save_records
from .traces import human_traces
from .world import run_episode

__all__ = ["SimHuman", "AmmHuman", "IntentHuman", "human_traces", "run_episode",
           "EpisodeRecord", "save_records", "load_records"]
