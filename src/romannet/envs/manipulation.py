"""The simulated tasks as Gymnasium environments.

- Observation: ``{"color": (H, W, 3) uint8, "height": (H, W) float32 metres, "holding": 0 | 1}`` on the task's
  map (rows along y, columns along x; the paper's 224 x 224, Ravens's 320 x 160).
- Action: a :class:`~romannet.sim.actions.PixelAction`, or its array form ``(primitive, rotation, row, column)``
  as integers, primitive indexing ("push", "pick", "place"): the primitive at the centre of map cell
  [row, column] with theta = rotation * 2 pi / R (``env.action_grid`` turns one into the other).
  A primitive the state or the task does not allow (a place with nothing held, a push in block stacking while
  holding...) is not executed and counts as a failed action. A Ravens pick-and-place is two steps: a pick
  (suction at the cell), then a place (at the cell, the gripper turned to theta).
- Reward: X, the sub-task indicator (the paper's baseline reward; the learner builds its TPG reward from ``info``);
  for partial-credit tasks (Ravens) the increment of the episode's partial-credit total P instead.
  Partial-credit tasks add ``info["total_reward"]``: the episode's total so far, in [0, 1].
- ``terminated`` when the goal is reached (Ravens: the total exceeds 0.99); ``truncated`` after 10 consecutive
  failed actions (the paper's cutoff) or when the task's actions are used up (the step cap; Ravens: its max
  steps, counted in pick-and-place pairs). ``info`` carries X, P, the outcome and the counters the metrics need.
- Action masks (for mask-aware learners such as sb3-contrib's MaskablePPO): ``env.action_masks()`` and
  ``info["action_mask"]`` (reset's and step's), a boolean vector in the ``MultiDiscrete`` layout: the per-dimension
  masks of lengths (3, R, H, W) one after the other; the primitives the state allows are True, and every
  rotation, row and column.
- Construction: ``preset=`` (``cpu``, ``paper``, ``ravens-cpu``, ``ravens`` or a TOML file) takes the workbench and
  the rotations from a preset, as ``romannet evaluate --preset`` does; explicit ``sim=`` and ``rotations=`` win.
  ``bench=`` runs the task on a workbench already built instead of a simulated one of ``sim``: a real robot's
  (:class:`~romannet.robot.bench.RobotBench`, for the tasks that run on a robot).
  An unknown keyword is a ``TypeError`` (wrappers such as TorchRL's ``GymEnv`` retry without it).
"""

from __future__ import annotations

import inspect
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from romannet.envs.config import EnvConfig
from romannet.errors import RomannetError
from romannet.sim import PRIMITIVES
from romannet.sim.actions import ActionGrid, PixelAction
from romannet.sim.bench import Bench
from romannet.sim.config import WorkbenchConfig
from romannet.sim.workbench import Outcome, Workbench
from romannet.tasks import TASKS, Task, make_task

#: The constructor's own keywords, besides the task's options.
_ENV_KEYWORDS = ("task", "sim", "rotations", "pick_span", "preset", "render_mode", "bench")

if TYPE_CHECKING:
    from romannet.config import RunConfig


class ManipulationEnv(gym.Env):
    """One task on one simulated workbench."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}  # noqa: RUF012 (Gymnasium's convention)

    def __init__(
        self,
        task: str | Task = "clutter-removal",
        sim: WorkbenchConfig | None = None,
        rotations: int | None = None,
        render_mode: str | None = None,
        preset: str | None = None,
        pick_span: str | None = None,
        bench: Bench | None = None,
        **task_options: Any,
    ) -> None:
        """``task`` by name with its options (``goal_height=``, ``objects=``, ``cases=``), or a task already built;
        the workbench ``sim`` (default: the preset's, else the task's own) and ``rotations`` (default: the
        preset's, else 18) and ``pick_span`` ("full" or "half", see ``EnvConfig``; default: the preset's, else
        "full"); ``bench``: a workbench already built (a robot's), in place of a simulated one of ``sim``."""
        _check_keywords(task, task_options)
        if bench is not None and sim is not None:
            raise RomannetError("give the environment a workbench (bench=) or its configuration (sim=), not both")
        self.task = task if isinstance(task, Task) else make_task(task, **task_options)
        if preset is not None:
            configured = _preset_config(preset, self.task.name)
            sim = sim or configured.sim
            rotations = configured.env.rotations if rotations is None else rotations
            pick_span = pick_span or configured.env.pick_span
        defaults = EnvConfig()
        pick_span = pick_span or defaults.pick_span
        if pick_span not in ("full", "half"):
            raise RomannetError(f"pick_span must be 'full' or 'half', got {pick_span!r}")
        self.bench: Bench = bench if bench is not None else Workbench(sim or self.task.default_workbench)
        self.action_grid = ActionGrid(defaults.rotations if rotations is None else rotations, self.bench.grid,
                                      ("pick",) if pick_span == "half" else ())
        self.render_mode = render_mode
        rows, cols = self.action_grid.shape
        max_height = self.bench.config.heightmap.max_height
        self.observation_space = spaces.Dict(
            {
                "color": spaces.Box(0, 255, (rows, cols, 3), np.uint8),
                "height": spaces.Box(0.0, max_height, (rows, cols), np.float32),
                "holding": spaces.Discrete(2),
            }
        )
        self.action_space = spaces.MultiDiscrete(list(self.action_grid.sizes))
        self.case = ""
        self._counters: dict[str, int] = {}
        self._progress = 0.0

    # -- Gymnasium --------------------------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """A new trial; ``options={"case": name}`` picks an arrangement case, ``{"mode": "train" | "test"}`` the
        split it is drawn from (default "train"; see :meth:`Task.set_mode`). The seed fixes the whole trial."""
        super().reset(seed=seed)
        trial_seed = seed if seed is not None else int(self.np_random.integers(2**31))
        self.bench.reset(trial_seed)
        self.task.set_mode((options or {}).get("mode", "train"))
        self.case = self.task.reset(self.bench, (options or {}).get("case"))
        self._counters = {"steps": 0, "consecutive_failures": 0, "picks": 0, "successful_picks": 0}
        self._progress = self.task.progress(self.bench)
        info = {"case": self.case, "seed": trial_seed, "ideal_actions": self.task.ideal_actions,
                "progress": self._progress, "allowed_primitives": self.allowed_primitives(),
                "action_mask": self.action_masks(), **self._credit()}
        return self._observation(), info

    def step(self, action: PixelAction | Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        action = PixelAction.of(action)
        primitive = action.primitive
        x, y, theta = self.action_grid.pose(action)
        counters = self._counters
        if primitive in self.allowed_primitives():
            outcome = self.bench.act(self.action_grid.world(action))
            judgement = self.task.judge(self.bench, outcome)
            success, progress, done, detail = (judgement.sub_task_success, judgement.progress, judgement.done,
                                               outcome.detail)
        else:
            outcome = None
            success, progress, done = False, self.task.progress(self.bench), False
            detail = f"{primitive} is not allowed now"
        counters["steps"] += 1
        counters["consecutive_failures"] = 0 if success else counters["consecutive_failures"] + 1
        if primitive == "pick":
            counters["picks"] += 1
            counters["successful_picks"] += int(success)
        limit = self.task.failure_cutoff
        cutoff = not done and limit is not None and counters["consecutive_failures"] >= limit
        holding = self.bench.held_object() is not None
        step_cap = not done and self.task.out_of_steps(counters["steps"], counters["picks"], holding)
        reward = progress - self._progress if self.task.partial_credit else float(success)
        self._progress = progress
        info = {
            "sub_task_success": success,
            "progress": progress,
            "primitive": primitive,
            "pose": (x, y, theta),
            "outcome": detail,
            "executed": outcome is not None,
            "changed_cells": outcome.changed_cells if isinstance(outcome, Outcome) else 0,
            "done": done,
            "cutoff": cutoff,
            "step_cap": step_cap,
            "case": self.case,
            "ideal_actions": self.task.ideal_actions,
            "allowed_primitives": self.allowed_primitives(),
            "action_mask": self.action_masks(),
            **counters,
            **self._credit(),
        }
        return self._observation(), reward, done, cutoff or step_cap, info

    def render(self) -> np.ndarray | None:
        """The camera's colour image (rgb_array)."""
        if self.render_mode != "rgb_array":
            return None
        return self.bench.observe().camera.color

    def close(self) -> None:
        self.bench.close()

    # -- for policies ------------------------------------------------------------------------------------------

    def allowed_primitives(self) -> tuple[str, ...]:
        """The primitives the current state allows."""
        return self.task.allowed_primitives(self.bench)

    def action_masks(self) -> np.ndarray:
        """The allowed actions in the ``MultiDiscrete`` layout that mask-aware learners read (sb3-contrib's
        MaskablePPO): the masks of the primitive, rotation, row and column dimensions, concatenated. Only the
        primitive depends on the state; every rotation and cell is a legal choice."""
        allowed = self.allowed_primitives()
        _, rotations, rows, cols = self.action_grid.sizes
        return np.concatenate([np.array([name in allowed for name in PRIMITIVES]),
                               np.ones(rotations + rows + cols, dtype=bool)])

    def _credit(self) -> dict[str, float]:
        """``total_reward`` for a partial-credit task, whose P is the episode's total (it starts at 0)."""
        return {"total_reward": self._progress} if self.task.partial_credit else {}

    def _observation(self) -> dict[str, Any]:
        observation = self.bench.observe()
        # Copies: the workbench caches its observation, and users keep what they are given.
        return {"color": observation.color.copy(), "height": observation.height.copy(),
                "holding": int(self.bench.held_object() is not None)}


def _check_keywords(task: str | Task, options: dict[str, Any]) -> None:
    """A ``TypeError`` naming any keyword that neither the environment nor its task takes, in the words Python uses
    for an unexpected keyword, which wrappers such as TorchRL's ``GymEnv`` look for before retrying without it."""
    if isinstance(task, Task):
        known: tuple[str, ...] = ()  # a task already built takes no options
    elif task in TASKS:
        parameters = inspect.signature(TASKS[task]).parameters.values()
        known = tuple(p.name for p in parameters if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY))
    else:
        return  # an unknown task is refused where it is made, with the list of known ones
    unknown = [name for name in options if name not in known]
    if unknown:
        names = ", ".join(f"'{name}'" for name in unknown)
        plural = "an unexpected keyword argument" if len(unknown) == 1 else "unexpected keyword arguments"
        label = task.name if isinstance(task, Task) else task
        raise TypeError(f"ManipulationEnv(task='{label}') got {plural} {names} "
                        f"(known: {', '.join((*_ENV_KEYWORDS, *known))})")


def _preset_config(preset: str, task: str) -> RunConfig:
    """The run configuration of ``preset`` for ``task``, as the command line builds it (the preset's ``[sim]`` over
    the task's own workbench; a preset of the other suite of tasks is refused)."""
    from romannet.config import load_config  # lazily: romannet.config gathers every layer, this one included

    return load_config(preset, [("task.name", task)])
