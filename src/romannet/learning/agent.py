"""The agent of trial-and-error PAC-RoManNet, written once: the paper's decision cycle (section III).

Every action goes through these steps, in this order:

1. decide: Q maps of the networks the state allows (``info["allowed_primitives"]``), all rotations in one batch,
   fed the colour and height maps and the previous action's Q map (zeros at the start of a trial);
2. learn on the previous transition, now that s_t's greedy Q is known (eq. 2 bootstraps with it): what becomes
   of it is the ``learn`` hook's (the Trainer labels it, trains, updates LAE and replays; an Ape-X actor hands it
   to the learner; the evaluation's greedy policy takes one SGD step on it);
3. explore: with probability epsilon a uniform choice among the action candidates, the top k of each allowed
   network's Q maps (eq. 9; per network, so that exploring tries every primitive, which a single top k dominated
   by one network would not), else the greedy action; no exploration at all when there is none to draw from.
   With ``learning.action_mask = "objects"`` both choices (and step 2's greedy Q) keep to the cells near
   objects (`object_mask`), with ``learning.pick_clearance`` their picks to those whose fingers clear the
   neighbours (`clear_picks`), and with ``learning.failure_memory`` away from the actions that failed since the
   last success (`forget_failures`);
4. act: the caller executes the chosen action in its environment;
5. reward: from the outcome's X and P, the TPG task-progress reward R_tp = W(Phi) X P (eq. 3; 0 on progress
   reversal), or X for the baseline method.

`Agent` does steps 1-3 and 5; `Rollout` adds step 4 and the trials of a training environment (its scenes, the
log row of every action, the current trial's actions for an exact resume), for the Trainer and the actors.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from scipy import ndimage, signal

from romannet.devices import to_device
from romannet.envs.manipulation import ManipulationEnv
from romannet.learning.config import LearningConfig, ModelConfig
from romannet.learning.exploration import DecayingEpsilonGreedy, LossAdjustedExploration, choose_action
from romannet.learning.step import action_reward
from romannet.models import PACRoManNet, Ranking, ScoredAction, rank_actions
from romannet.sim.actions import PixelAction
from romannet.sim.grippers import ParallelJawGripper
from romannet.sim.workbench import PICK_DEPTH, PICK_FLOOR

Exploration = LossAdjustedExploration | DecayingEpsilonGreedy


@dataclass
class Pending:
    """The last executed transition, waiting for the next state's Q value to be labelled (eq. 2)."""

    iteration: int
    color: np.ndarray  # (H, W, 3) uint8
    height: np.ndarray  # (H, W) float32 metres
    prev_q: np.ndarray  # (H, W) float32: the Q map that was the input for this decision
    action: PixelAction
    reward: float
    success: bool
    prediction: float  # Q at the executed pixel when it was chosen


#: What a learner does with a completed transition and s_{t+1}'s greedy Q (0 across the end of a trial); it
#: returns the label and loss it learned with, if it learned.
Learn = Callable[[Pending, float], dict[str, float] | None]


@dataclass(frozen=True)
class Decision:
    """One pass of steps 1-3: the chosen action and its Q, whether it explored with which epsilon, and what the
    learner reported of the previous transition (None if nothing was learned)."""

    action: PixelAction
    q: float
    explored: bool
    epsilon: float
    learned: dict[str, float] | None


def build_model(model: ModelConfig, env: ManipulationEnv, device: torch.device | None = None) -> PACRoManNet:
    """PushNet / PickNet / PlaceNet for the task's primitives, R rotations as the environment's, on ``device``
    (default: the CPU). The initial weights are drawn on the CPU, so a seed gives the same ones on any device."""
    net = PACRoManNet(channels=model.channels, rotations=env.action_grid.rotations, use_prev_q=model.use_prev_q,
                      primitives=env.task.primitives, dropout=model.dropout, precision=model.precision,
                      head_init=model.head_init, initial_q=model.initial_q, half_turn=env.action_grid.half_turn,
                      channels_last=model.channels_last)
    return net if device is None else net.to(device)


def decision_mode(model: PACRoManNet, norm: str) -> None:
    """Dropout off; batch norm with the statistics of the observation at hand (``norm="batch"``, as the
    one-observation learning step normalises, and as VPG's nets run in training mode throughout) or with the
    running statistics (``"running"``, PyTorch's eval mode), which lag behind the weights early in a run."""
    model.train(norm == "batch")
    for module in model.modules():
        if isinstance(module, torch.nn.Dropout):
            module.eval()


def decide(model: PACRoManNet, observation: dict[str, Any], prev_q: np.ndarray | None,
           primitives: tuple[str, ...], norm: str = "batch") -> dict[str, torch.Tensor]:
    """Q maps {primitive: (R, H, W)} of the allowed networks for one observation (no gradients)."""
    mode = model.training
    decision_mode(model, norm)
    with torch.no_grad():
        q_maps = model(observation["color"][None], observation["height"][None],
                       None if prev_q is None else prev_q[None], primitives)
    model.train(mode)
    return {primitive: maps[0] for primitive, maps in q_maps.items()}


def make_exploration(learning: LearningConfig) -> Exploration:
    """LAE (eq. 7-8) for PAC-RoManNet, decaying epsilon-greedy for the baseline and TPG methods."""
    if learning.method == "pac-romannet":
        return LossAdjustedExploration(epsilon=learning.initial_epsilon, beta=learning.lae_beta,
                                       sigma=learning.lae_sigma, alpha=learning.lae_alpha, window=learning.lae_window)
    return DecayingEpsilonGreedy(start=learning.initial_epsilon, decay=learning.epsilon_decay,
                                 floor=learning.epsilon_floor)


def object_mask(height: np.ndarray, resolution: float, min_height: float, dilation: float) -> np.ndarray:
    """(H, W) bool: the cells within ``dilation`` metres of a cell of ``height`` (H, W, metres) above ``min_height``
    metres, at ``resolution`` metres a cell; every cell where no cell is that high (an empty table)."""
    occupied = height > min_height
    if not occupied.any():
        return np.ones(height.shape, dtype=bool)
    radius = int(dilation / resolution)
    if radius == 0:
        return occupied
    offsets = np.arange(-radius, radius + 1)
    disk = offsets[:, None] ** 2 + offsets[None, :] ** 2 <= radius**2
    return ndimage.binary_dilation(occupied, structure=disk)


def clear_picks(height: np.ndarray, resolution: float, angles: np.ndarray, margin: float = 0.0,
                on_object: bool = False) -> np.ndarray:
    """(R, H, W) bool: the parallel-jaw picks at each cell of ``height`` (H, W, metres; ``resolution`` metres a cell)
    and each yaw of ``angles`` (R,) radians that have something to close on and no finger landing on anything first,
    as the workbench's pick sees it (sim/workbench.py, sim/grippers.py): a cell above the fingertips' lowest height
    (PICK_FLOOR) between the open jaws (within the opening's half along the closing axis, within half a finger's width
    across it), and none under either finger (the finger's thickness beyond the opening) above the height the
    fingertips close at (``grasp_height`` of the pick cell). A cell belongs to a region when its centre lies in it; off
    the map is the table. The map cannot tell a neighbour under a finger from the picked block reaching under it
    (a block wider than the opening grasped along its length): either stops the finger. ``margin`` (metres) widens
    each finger's region inward, into the opening, so that a pick keeps that much room between the jaws and what
    they close on: off-centre picks and blocks nearly as wide as the opening are barred too. ``on_object``: the pick
    cell itself stands above PICK_FLOOR too (not the table beside a block, or a gap between two)."""
    inner, (thickness, width) = ParallelJawGripper.max_opening / 2, ParallelJawGripper.finger_size[:2]
    reach = math.ceil((inner + thickness + width) / resolution)
    offsets = np.arange(-reach, reach + 1) * resolution
    dy, dx = offsets[:, None], offsets[None, :]  # rows run along +y, columns along +x
    grasp = np.maximum(height - PICK_DEPTH, PICK_FLOOR)
    standing = (height > PICK_FLOOR).astype(np.float32)
    rows, cols = height.shape
    padded = np.pad(height, reach)  # off the map: the table
    clear = np.empty((len(angles), *height.shape), dtype=bool)
    for r, theta in enumerate(angles):
        along = np.abs(dx * math.cos(theta) + dy * math.sin(theta))
        across = np.abs(-dx * math.sin(theta) + dy * math.cos(theta)) <= width / 2
        # something to close on: a count of the cells above the floor, by FFT (the region spans hundreds of cells at
        # the paper's 2 mm); under the fingers: the highest cell, one array-wide maximum per cell of their footprint
        between = signal.fftconvolve(standing, (across & (along < inner)).astype(np.float32), mode="same") > 0.5
        fingers = np.zeros_like(height)
        for dr, dc in np.argwhere(across & (along >= inner - margin) & (along < inner + thickness)):
            np.maximum(fingers, padded[dr:dr + rows, dc:dc + cols], out=fingers)
        clear[r] = between & (fingers <= grasp)
    if on_object:
        clear &= height > PICK_FLOOR
    return clear


def masked(q_maps: dict[str, torch.Tensor], mask: np.ndarray) -> dict[str, torch.Tensor]:
    """The Q maps {primitive: (R, H, W)} with -inf outside ``mask`` (H, W), so that no choice falls there."""
    keep = to_device(mask, next(iter(q_maps.values())).device)
    return {primitive: maps.masked_fill(~keep, float("-inf")) for primitive, maps in q_maps.items()}


def forget_failures(q_maps: dict[str, torch.Tensor], failed: list[PixelAction],
                    radius_cells: float) -> dict[str, torch.Tensor]:
    """The Q maps {primitive: (R, H, W)} with -inf at the cells within ``radius_cells`` of each failed action, at its
    primitive and rotation; a primitive whose every choice that would leave keeps its maps as they are."""
    out = dict(q_maps)
    for primitive, maps in q_maps.items():
        mine = [action for action in failed if action.primitive == primitive]
        if not mine:
            continue
        _, rows, cols = maps.shape
        grid_rows, grid_cols = np.ogrid[:rows, :cols]
        barred = np.zeros(maps.shape, dtype=bool)
        for action in mine:
            barred[action.rotation] |= (grid_rows - action.row) ** 2 + (grid_cols - action.col) ** 2 <= radius_cells**2
        if not barred.all():
            out[primitive] = maps.masked_fill(to_device(barred, maps.device), float("-inf"))
    return out


class Agent:
    """Steps 1-3 and 5 of the decision cycle with one model; ``learn`` is step 2's hook, ``exploration`` and ``rng``
    step 3's (None: always greedy)."""

    def __init__(self, model: PACRoManNet, learning: LearningConfig, learn: Learn,
                 exploration: Exploration | None = None, rng: np.random.Generator | None = None,
                 resolution: float | None = None, *, training: bool = False) -> None:
        """``resolution``: the maps' metres a cell, which ``learning.action_mask = "objects"`` needs; ``training``:
        the agent acts in training trials (where ``learning.failure_memory_in_training`` and
        ``learning.pick_clearance_in_training`` say whether it remembers its failures and keeps its picks clear),
        not in evaluations."""
        self.remembers_failures = learning.failure_memory and (learning.failure_memory_in_training or not training)
        self.clears_picks = learning.pick_clearance and (learning.pick_clearance_in_training or not training)
        if (learning.action_mask == "objects" or self.clears_picks or self.remembers_failures) and (
                resolution is None):
            raise ValueError("the objects action mask, the pick clearance and the failure memory need the maps' "
                             "resolution")
        self.model, self.learning, self.learn = model, learning, learn
        self.exploration, self.rng, self.resolution = exploration, rng, resolution
        self.pending: Pending | None = None
        self.prev_q: np.ndarray | None = None  # the previous-action Q input; None (zeros) at a trial's start
        self.last_q: dict[str, torch.Tensor] = {}  # the Q maps of the last decision
        self.failed: list[PixelAction] = []  # the actions failed since the trial's last success
        self.progress = 0.0  # P of the state the pending action was chosen in, for eq. 3's reversal rule

    def start_trial(self) -> None:
        """A new trial: no previous action, so no previous-action Q input and nothing to learn on."""
        self.pending = None
        self.prev_q = None
        self.failed = []

    def act(self, observation: dict[str, Any], info: dict[str, Any], iteration: int = 0) -> Decision:
        """Steps 1-3 on the observation and the environment's last ``info``; the chosen action becomes the
        pending transition (of ``iteration``) until its outcome is rewarded (``reward``) and learned on."""
        if self.pending is None:  # a trial's first action: P of the scene it starts from
            self.progress = float(info["progress"])
        q_maps = decide(self.model, observation, self.prev_q, tuple(info["allowed_primitives"]),
                        self.learning.decision_norm)  # step 1
        choices = q_maps
        if self.learning.action_mask == "objects":
            learning = self.learning
            choices = masked(q_maps, object_mask(observation["height"], self.resolution, learning.mask_height_m,
                                                 learning.mask_dilation_m))
        if self.clears_picks and "pick" in choices:
            choices = self.clear_of_obstacles(choices, observation["height"])
        if self.remembers_failures and self.failed:
            choices = forget_failures(choices, self.failed, int(self.learning.memory_radius_m / self.resolution))
        # the decision's one transfer to the host: the greedy action and, to explore, each network's top k
        ranking = rank_actions(choices, self.learning.top_k if self.explores else 0)
        learned = self.learn_pending(next_max_q=ranking.greedy.q)  # step 2: eq. 2 bootstraps with s_t's greedy Q
        choice, explored, epsilon = self.explore(ranking)  # step 3
        action = choice.action
        self.pending = Pending(iteration, observation["color"], observation["height"],
                               self._prev_q_input(observation), action, 0.0, False, choice.q)
        # the chosen map, the next decision's input and the replay's (host memory)
        self.prev_q = q_maps[action.primitive][action.rotation].cpu().numpy().astype(np.float32)
        self.last_q = q_maps
        return Decision(action, choice.q, explored, epsilon, learned)

    def clear_of_obstacles(self, choices: dict[str, torch.Tensor], height: np.ndarray) -> dict[str, torch.Tensor]:
        """``choices`` with -inf at the picks that ``clear_picks`` finds blocked or empty on ``height`` (H, W,
        metres), unless every pick is."""
        learning = self.learning
        clear = clear_picks(height, self.resolution, self.model.angles_of("pick").numpy(),
                            learning.pick_clearance_margin_m, learning.pick_clearance_on_object)
        if not clear.any():
            return choices
        picks = choices["pick"]
        return {**choices, "pick": picks.masked_fill(~to_device(clear, picks.device), float("-inf"))}

    @property
    def explores(self) -> bool:
        """Whether step 3 may explore (an exploration and a random generator), or is always greedy."""
        return self.exploration is not None and self.rng is not None

    def explore(self, ranking: Ranking) -> tuple[ScoredAction, bool, float]:
        """Step 3, eq. 9, on the decision's ranking: (the chosen action, whether it explored, epsilon)."""
        greedy = ranking.greedy
        if not self.explores:
            return greedy, False, 0.0
        candidates = [action for top in ranking.top.values() for action in top
                      if action.q > float("-inf")]  # none outside the action mask
        epsilon = self.exploration.epsilon
        choice, explored = choose_action(candidates, greedy, epsilon, self.rng)
        return choice, explored, epsilon

    def reward(self, info: dict[str, Any]) -> float:
        """Step 5: the pending action's reward (eq. 3) from its outcome's X and P (``info``)."""
        assert self.pending is not None, "reward follows act"
        success, progress = bool(info["sub_task_success"]), float(info["progress"])
        reward = action_reward(self.learning, self.pending.action.primitive, success, progress, self.progress)
        self.pending.reward, self.pending.success = reward, success
        self.progress = progress
        self.failed = [] if success else [*self.failed, self.pending.action]
        return reward

    def end_trial(self) -> dict[str, float] | None:
        """The trial ended: its last transition is learned on with no future reward (eq. 2 with Q = 0)."""
        return self.learn_pending(next_max_q=0.0)

    def learn_pending(self, next_max_q: float) -> dict[str, float] | None:
        """Hand the pending transition (if any) to the ``learn`` hook."""
        pending, self.pending = self.pending, None
        return None if pending is None else self.learn(pending, float(next_max_q))

    def _prev_q_input(self, observation: dict[str, Any]) -> np.ndarray:
        if self.prev_q is None:
            return np.zeros(observation["height"].shape, dtype=np.float32)
        return self.prev_q


class Rollout:
    """An agent's trials on a training environment: scenes from ``trial_seed(trial)``, step 4 (the action
    executed), the log row of every action, and the current trial's actions (a resume replays them)."""

    def __init__(self, env: ManipulationEnv, agent: Agent, trial_seed: Callable[[int], int]) -> None:
        self.env, self.agent, self.trial_seed = env, agent, trial_seed
        self.trial = 0
        self.trial_actions: list[list[int]] = []
        self.observation: dict[str, Any] = {}
        self.info: dict[str, Any] = {}

    def prepare(self) -> None:
        """The first trial starts when the run does (a resumed run has rebuilt its current one)."""
        if not self.observation:
            self.start_trial(self.trial)

    def start_trial(self, trial: int) -> None:
        """Reset the environment for trial number ``trial``."""
        self.trial = trial
        self.observation, self.info = self.env.reset(seed=self.trial_seed(trial))
        self.trial_actions = []
        self.agent.start_trial()

    def step(self, iteration: int) -> dict[str, Any]:
        """One action through the whole cycle; returns its log row (the label and loss are those the learner
        reported of the previous action, if it learned)."""
        agent = self.agent
        decision = agent.act(self.observation, self.info, iteration)  # steps 1-3
        action = decision.action
        observation, _, terminated, truncated, info = self.env.step(action)  # step 4
        reward = agent.reward(info)  # step 5, eq. 3
        self.trial_actions.append(action.to_array().tolist())
        x, y, theta = info["pose"]
        learned = decision.learned or {"label": None, "loss": None}
        row = {
            "iteration": iteration, "trial": self.trial, "primitive": action.primitive, "rotation": action.rotation,
            "row": action.row, "col": action.col, "x": x, "y": y, "theta": theta, "X": agent.pending.success,
            "P": agent.progress, "reward": reward, "prediction": decision.q, "epsilon": decision.epsilon,
            "explored": decision.explored, "label": learned["label"], "loss": learned["loss"],
            "done": bool(terminated), "trial_end": bool(terminated or truncated),
        }
        if terminated or truncated:
            agent.end_trial()
            self.start_trial(self.trial + 1)
        else:
            self.observation, self.info = observation, info
        return row

    def rebuild(self, trial: int, actions: list[list[int]]) -> None:
        """Rebuild trial ``trial`` after ``actions`` (the simulator is deterministic), for a resume."""
        self.start_trial(trial)
        for action in actions:
            self.observation, _, _, _, self.info = self.env.step(np.array(action, dtype=np.int64))
            self.agent.progress = float(self.info["progress"])
        self.trial_actions = [list(action) for action in actions]
