"""Gymnasium environments of every task, registered on import as ``romannet/<TaskName>-v0`` (the task's name in
CamelCase: clutter-removal -> ``romannet/ClutterRemoval-v0``, place-red-in-green -> ``romannet/PlaceRedInGreen-v0``).
"""

from __future__ import annotations

import gymnasium

from romannet.envs.manipulation import ManipulationEnv
from romannet.tasks import TASKS

ENV_IDS = {name: f"romannet/{''.join(word.capitalize() for word in name.split('-'))}-v0" for name in TASKS}

for _task, _env_id in ENV_IDS.items():
    if _env_id not in gymnasium.registry:
        gymnasium.register(id=_env_id, entry_point="romannet.envs.manipulation:ManipulationEnv",
                           kwargs={"task": _task})

__all__ = ["ENV_IDS", "ManipulationEnv"]
