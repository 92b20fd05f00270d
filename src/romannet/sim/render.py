"""What the robot sees of one scene, written to a folder (``romannet render``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import numpy as np

from romannet.sim.arrangements import find_case, load_arrangements
from romannet.sim.config import WorkbenchConfig
from romannet.sim.workbench import Workbench


def render_scene(sim: WorkbenchConfig, out: Path, seed: int, objects: int, cases: Path | None = None,
                 case_name: str | None = None) -> tuple[dict[str, Any], tuple[int, int]]:
    """Spawn ``objects`` random blocks (or the case ``case_name`` of the arrangement file ``cases``, default its
    first) on a workbench of ``sim`` seeded by ``seed``, and write to ``out``: color.png (the colour map),
    heightmap.npy (float32 metres, (H, W)), camera.png and camera_depth.npy (the camera's colour and metric depth)
    and scene.json (workspace, map resolution, camera, every object's shape, colour and pose). Returns the scene's
    description and the map's (H, W)."""
    case = None
    if cases is not None:
        arrangements = load_arrangements(cases)
        case = find_case(arrangements, case_name) if case_name else arrangements[0]
    with Workbench(sim, seed=seed) as bench:
        if case is not None:
            bench.load_case(case)
        else:
            bench.drop_random(objects)
        observation = bench.observe()
        scene = bench.describe()
    if case is not None:
        scene["case"] = {"name": case.name, "description": case.description, "file": str(cases)}
    out.mkdir(parents=True, exist_ok=True)
    iio.imwrite(out / "color.png", observation.color)
    np.save(out / "heightmap.npy", observation.height)
    iio.imwrite(out / "camera.png", observation.camera.color)
    np.save(out / "camera_depth.npy", observation.camera.depth)
    (out / "scene.json").write_text(json.dumps(scene, indent=2) + "\n")
    return scene, observation.height.shape
