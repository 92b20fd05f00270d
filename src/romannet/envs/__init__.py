"""Gymnasium environments of the paper's tasks, registered on import as ``romannet/<Task>-v0``."""

from __future__ import annotations

import gymnasium

from romannet.envs.manipulation import ManipulationEnv

ENV_IDS = {
    "clutter-removal": "romannet/ClutterRemoval-v0",
    "challenging-arrangements": "romannet/ChallengingArrangements-v0",
    "block-stacking": "romannet/BlockStacking-v0",
}

for _task, _env_id in ENV_IDS.items():
    if _env_id not in gymnasium.registry:
        gymnasium.register(id=_env_id, entry_point="romannet.envs.manipulation:ManipulationEnv",
                           kwargs={"task": _task})

__all__ = ["ENV_IDS", "ManipulationEnv"]
