"""Watching a policy: an episode as the camera sees it beside the height map, each action drawn on the map (with
a learned policy, over the Q map of the executed primitive and rotation), written as a GIF or an MP4 (MP4 needs
the ``video`` extra, imageio-ffmpeg)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import torch
from PIL import Image, ImageDraw

from romannet.envs.manipulation import ManipulationEnv
from romannet.envs.policies import Policy
from romannet.errors import RomannetError
from romannet.sim.actions import PixelAction

_PANEL = 320  # pixels a side of the height-map panel
_COLORS = {"push": (255, 200, 0), "pick": (0, 220, 120), "place": (80, 160, 255)}
_MAX_VISIBLE_HEIGHT = 0.15  # m: the top of the height map's grey scale


def height_panel(height: np.ndarray) -> Image.Image:
    """The height map (H, W) metres as a grey image _PANEL pixels high (W / H times that wide), drawn with +y up
    (the last row at the top) so that it matches the camera's view from above."""
    grey = (np.clip(np.flipud(height) / _MAX_VISIBLE_HEIGHT, 0.0, 1.0) * 255).astype(np.uint8)
    width = round(_PANEL * height.shape[1] / height.shape[0])
    return Image.fromarray(grey).convert("RGB").resize((width, _PANEL), Image.NEAREST)


def overlay_q(panel: Image.Image, q_map: np.ndarray) -> Image.Image:
    """Blend a Q map (H, W) onto a height-map panel as a heat map (red = high), flipped like the panel."""
    low, high = float(q_map.min()), float(q_map.max())
    scaled = (np.flipud(q_map) - low) / (high - low) if high > low else np.zeros_like(q_map)
    heat = np.zeros((*q_map.shape, 3), dtype=np.uint8)
    heat[..., 0] = (scaled * 255).astype(np.uint8)
    heat[..., 2] = ((1 - scaled) * 120).astype(np.uint8)
    heat_image = Image.fromarray(heat).resize(panel.size, Image.NEAREST)
    return Image.blend(panel, heat_image, 0.45)


def draw_action(panel: Image.Image, map_rows: int, resolution: float, row: int, col: int, theta: float,
                primitive: str, success: bool) -> None:
    """Mark a pixel action on a height-map panel of a map of ``map_rows`` rows at ``resolution`` m a cell: a dot
    at the cell and a line along the gripper's x axis (a push: its 0.10 m path; a pick or place: 0.04 m either
    way across the jaws' closing direction); green outline if it succeeded."""
    scale = _PANEL / map_rows  # panel pixels a cell
    centre = np.array([(col + 0.5) * scale, (map_rows - row - 0.5) * scale])  # the panel shows +y up
    direction = np.array([math.cos(theta), -math.sin(theta)])
    length = (0.10 if primitive == "push" else 0.04) / resolution * scale
    start = centre if primitive == "push" else centre - direction * length
    end = centre + direction * length
    draw = ImageDraw.Draw(panel)
    color = _COLORS[primitive]
    draw.line([tuple(start), tuple(end)], fill=color, width=3)
    radius = 5
    outline = (0, 255, 0) if success else (255, 0, 0)
    draw.ellipse([*(centre - radius), *(centre + radius)], fill=color, outline=outline, width=2)


def compose_frame(camera: np.ndarray, panel: Image.Image, caption: str) -> np.ndarray:
    """The camera image and the height-map panel side by side with a caption below, (h, w, 3) uint8."""
    camera_image = Image.fromarray(camera)
    camera_image = camera_image.resize((round(camera_image.width * _PANEL / camera_image.height), _PANEL))
    frame = Image.new("RGB", (camera_image.width + panel.width, _PANEL + 24), (20, 20, 20))
    frame.paste(camera_image, (0, 0))
    frame.paste(panel, (camera_image.width, 0))
    ImageDraw.Draw(frame).text((6, _PANEL + 6), caption, fill=(230, 230, 230))
    return np.asarray(frame)


def record_episode(env: ManipulationEnv, policy: Policy, seed: int, case: str | None) -> list[np.ndarray]:
    """Run one trial and return its frames: the start, then one frame per action showing it on the map it
    was chosen from, and the final state."""
    observation, info = env.reset(seed=seed, options={"case": case})
    policy.reset(seed)
    frames = [compose_frame(env.bench.observe().camera.color, height_panel(observation["height"]),
                            f"{env.case}  start  P = {info['progress']:.2f}")]
    terminated = truncated = False
    step = 0
    while not (terminated or truncated):
        action = PixelAction.of(policy.act(observation, info))  # a policy of one's own may give the array form
        camera, panel = env.bench.observe().camera.color, height_panel(observation["height"])
        q_maps = getattr(policy, "last_q", None)  # a learned policy shows the Q maps it decided from
        if q_maps:
            chosen = q_maps[action.primitive][action.rotation]
            panel = overlay_q(panel, torch.as_tensor(chosen).cpu().numpy())
        observation, _, terminated, truncated, info = env.step(action)
        step += 1
        draw_action(panel, observation["height"].shape[0], env.bench.grid.resolution, action.row, action.col,
                    info["pose"][2], info["primitive"], info["sub_task_success"])
        caption = (f"{env.case}  step {step}: {info['primitive']} r={action.rotation}"
                   f"  X={int(info['sub_task_success'])}  P={info['progress']:.2f}  {info['outcome']}")
        frames.append(compose_frame(camera, panel, caption))
    ending = "goal reached" if terminated else ("10 failures in a row" if info["cutoff"] else "step cap")
    frames.append(compose_frame(env.bench.observe().camera.color, height_panel(observation["height"]),
                                f"{env.case}  end after {step} actions: {ending}"))
    return frames


def write_video(frames: list[np.ndarray], path: Path, fps: float = 1.5) -> None:
    """Write frames as a GIF or an MP4, chosen by the file's extension."""
    import imageio.v3 as iio

    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise RomannetError(f"{path}: the episode must be written as .gif or .mp4")
    path.parent.mkdir(parents=True, exist_ok=True)
    options: dict[str, Any]
    if suffix == ".gif":
        options = {"duration": 1000 / fps, "loop": 0}
    else:
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise RomannetError("writing .mp4 needs imageio-ffmpeg: pip install 'romannet[video]'") from None
        options = {"fps": fps, "codec": "libx264"}
        frames = [_pad_to_blocks(frame) for frame in frames]
    iio.imwrite(path, np.stack(frames), **options)


def _pad_to_blocks(frame: np.ndarray, block: int = 16) -> np.ndarray:
    """Pad to sides that are multiples of the codec's 16-pixel macro blocks."""
    rows, cols = -frame.shape[0] % block, -frame.shape[1] % block
    return np.pad(frame, ((0, rows), (0, cols), (0, 0)))
