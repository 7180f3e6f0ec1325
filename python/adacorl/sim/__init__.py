"""The world (thesis Sec. 5.6): simulated humans and the one closed loop, run in Rust.

The world is never the planner's model: the human acting in it is a teammate (a simulated
:class:`SimHuman` -- the non-Markovian ground truth of Ch. 5 or any AMM --, a study
participant, a replayed trace or a person), the robot a policy (R-DESPOT, silent or with
messages, the hand-crafted rules, a script). :func:`run` plays a whole episode,
:class:`Loop` one step at a time; both give one :class:`EpisodeRecord`.
"""

from .humans import AmmHuman, IntentHuman, SimHuman
from .loop import Loop, StepOutcome, run
from .policies import (CommRules, DespotPolicy, ExternalPolicy, RulesPolicy,
                       ScriptedPolicy)
from .pomdp_episode import Episode, run_pomdp_episode
from .records import EpisodeRecord, load_records, save_records
from .teammates import (ExternalTeammate, Participant, ReplayedTrace, SimulatedHuman,
                        Teammate)
from .traces import human_traces
from .world import run_episode

__all__ = ["Loop", "run", "StepOutcome", "SimulatedHuman", "ReplayedTrace", "Participant",
           "ExternalTeammate", "Teammate", "DespotPolicy", "RulesPolicy", "ScriptedPolicy",
           "ExternalPolicy", "CommRules", "SimHuman", "AmmHuman", "IntentHuman",
           "human_traces", "run_episode", "run_pomdp_episode", "Episode", "EpisodeRecord",
           "save_records", "load_records"]
