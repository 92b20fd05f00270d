"""What the environment needs of a workbench, so that a real robot's bench can stand where the simulated one does.

:class:`~romannet.sim.workbench.Workbench` (the simulation) and :class:`~romannet.robot.bench.RobotBench` (a camera
and an arm) are both one. A task whose ``on_robot`` is set judges from these alone (the maps and the primitives'
outcomes), never from a simulator's state, so it runs on either.
"""

from __future__ import annotations

from typing import Protocol

from romannet.sim.actions import WorldAction
from romannet.sim.config import WorkbenchConfig
from romannet.sim.heightmap import MapGrid
from romannet.sim.workbench import Observation, Outcome


class Bench(Protocol):
    """A workbench: the maps of what the camera sees and the three primitives, in the workspace frame (metres,
    radians; see :mod:`romannet.sim.workbench`)."""

    #: The workspace, the height map's settings and the end effector (its other sections are the simulation's).
    config: WorkbenchConfig
    #: The height map's grid over the workspace.
    grid: MapGrid

    def reset(self, seed: int) -> None:
        """A new trial; ``seed`` fixes what the bench draws at random (the simulation empties its scene)."""

    def observe(self) -> Observation:
        """The colour and height maps of the scene now, and the camera's frame."""
        ...

    def act(self, action: WorldAction) -> Outcome:
        """Execute one primitive; its outcome says whether it succeeded."""
        ...

    def held_object(self) -> object | None:
        """What the end effector holds, if anything."""
        ...

    def close(self) -> None:
        """Release the bench's resources."""
