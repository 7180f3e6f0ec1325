"""Communication decision-making (thesis Ch. 6): deciding if, when and what to tell, ask or
command, jointly with the robot's actions, in one POMDP."""

from .compile import CommModel, compile_comm
from .spec import Ask, Command, CommSpec, CostModel, Inform, Override, Responses, message_cost

__all__ = ["Inform", "Ask", "Command", "Override", "CostModel", "Responses", "CommSpec",
           "message_cost", "CommModel", "compile_comm"]
