"""Who moves the master's hands, per master kind: a teleop env's `operator` (cdpr_gym.teleop.env.Teleop).

"agent" (sim): the env's action is the two hands' targets; "scripted" (sim): the task's expert; "keyboard" (sim): a
person at the keyboard (and a gamepad); "human" (dynamixel): the person at the real master's handles. All but
"agent" move the hands themselves (the env steps with None): they are what records and what lerobot teleoperates.
"""

from __future__ import annotations

__all__ = ["MASTERS", "OPERATORS", "SELF_MOVING", "DEFAULT_OPERATOR", "RECORDING_OPERATORS"]

MASTERS = ("sim", "dynamixel")
OPERATORS = {"sim": ("agent", "scripted", "keyboard"), "dynamixel": ("human",)}
#: the operators that move the hands themselves, per master
SELF_MOVING = {master: tuple(o for o in ops if o != "agent") for master, ops in OPERATORS.items()}
#: the operator a person at each master is
DEFAULT_OPERATOR = {"sim": "keyboard", "dynamixel": "human"}
#: who a recorder's --operator may be per --master: "none" steps the follower with the scripted expert's targets;
#: "keyboard" at the real master is the person at its handles with the recorder's keys beside its pedals
RECORDING_OPERATORS = {"none": ("scripted",), "sim": SELF_MOVING["sim"], "dynamixel": ("keyboard", "human")}
