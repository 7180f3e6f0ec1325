"""ADACORL step 3 (thesis Sec. 5.4): the robot's POMDP from the task and the human's AMM."""

from .compile import RobotPomdp, compile

__all__ = ["RobotPomdp", "compile"]
