"""Standard environment interfaces of adacorl's tasks: Gymnasium (the robot as the agent,
the simulated human inside), PettingZoo (both teammates as agents) and Minari (the human's
episodes as an offline dataset)."""

from .minari_export import export_minari
from .overcooked_env import OvercookedEnv, OvercookedParallelEnv
from .parallel_env import TeamEnv
from .robot_env import RobotEnv, make_kitchen_env

__all__ = ["RobotEnv", "make_kitchen_env", "TeamEnv", "export_minari", "OvercookedEnv",
           "OvercookedParallelEnv"]
