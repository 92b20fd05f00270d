"""block-insertion: an L-shaped block (a 0.08 x 0.03 bar and a 0.03 x 0.08 bar meeting at a right angle, 0.04 m
tall) and its L-shaped fixture (walls 0.002 m thick and 0.04 m tall around an L hole, as Ravens's fixture.urdf);
put the block into the fixture.

The block's origin is the centre of its bounding box, which is also the centre of the smallest disc about it
(radius 0.057 m): a turn about the origin moves its ends least. The fixture's frame is that of the inserted block.
Binary credit: the block within 0.01 m and 15 degrees of the fixture's pose (an L looks the same only after a
full turn). 3 pick-and-place pairs at most.
"""

from __future__ import annotations

from romannet.sim.shapes import Part, Shape
from romannet.sim.workbench import Workbench
from romannet.tasks.ravens.base import RAVENS_COLORS, Goal, NoRoom, PoseGoal, RavensTask, planar_pose

_SIDE = 0.08  # m: each bar's length, the L's bounding box a side
_BAR = 0.03  # m: each bar's width
_TALL = 0.04  # m
#: Clearance (m) between the block and the walls on every side: the ravens-cpu action grid (20-degree turns,
#: 6.25 mm cells) lands the block up to 10 degrees and half a cell per axis off its place; the L's outline,
#: turned and shifted that much, clears walls 12 mm out (10 mm take the turn alone).
PLAY = 0.012
_WALL = 0.002  # m thick, Ravens's fixture.urdf
_WALL_TALL = 0.04  # m, Ravens's fixture.urdf


def _box(x0: float, x1: float, y0: float, y1: float, height: float) -> Part:
    """A box part covering [x0, x1] x [y0, y1] (m) of the body frame, ``height`` tall, about the body's mid-height."""
    half_extents = ((x1 - x0) / 2, (y1 - y0) / 2, height / 2)
    return Part("box", offset=((x0 + x1) / 2, (y0 + y1) / 2, 0.0), half_extents=half_extents)


def _ell_extent(grow: float) -> tuple[float, float]:
    """(outer, inner) of the L grown by ``grow`` (m) a side: it covers [-outer, outer] along its x bar (y from
    -outer to inner) and along its y bar (x from -outer to inner)."""
    return _SIDE / 2 + grow, _BAR - _SIDE / 2 + grow


def _ell() -> Shape:
    """The L block: the x bar along its -y side, the y bar along its -x side."""
    outer, inner = _ell_extent(0.0)
    return Shape("ell", (_SIDE, _SIDE, _TALL),
                 (_box(-outer, outer, -outer, inner, _TALL), _box(-outer, inner, inner, outer, _TALL)))


def _fixture() -> Shape:
    """Walls ``_WALL`` thick around the L grown by ``PLAY``; open at the bottom (the table is the hole's floor)."""
    outer, inner = _ell_extent(PLAY)
    rim = outer + _WALL
    walls = (
        _box(-rim, rim, -rim, -outer, _WALL_TALL),  # along the x bar's outer side
        _box(-rim, -outer, -outer, rim, _WALL_TALL),  # along the y bar's outer side
        _box(outer, rim, -outer, inner + _WALL, _WALL_TALL),  # the x bar's end
        _box(-outer, inner + _WALL, outer, rim, _WALL_TALL),  # the y bar's end
        _box(inner, outer, inner, inner + _WALL, _WALL_TALL),  # the x bar's inner side
        _box(inner, inner + _WALL, inner + _WALL, outer, _WALL_TALL),  # the y bar's inner side
    )
    return Shape("ell-fixture", (2 * rim, 2 * rim, _WALL_TALL), walls)


ELL = _ell()
FIXTURE = _fixture()


class BlockInsertion(RavensTask):
    """An L block into its L fixture."""

    name = "block-insertion"
    max_steps = 3
    revision = 3  # 2: Ravens's grey fixture; 3: Ravens's thin, tall walls and Ravens's red

    def build(self, bench: Workbench) -> list[Goal]:
        fixture = self.add_fixture(bench, FIXTURE, RAVENS_COLORS["grey"])  # Ravens's fixture.urdf grey
        block = self.add_object(bench, ELL, RAVENS_COLORS["red"])
        if fixture is None or block is None:
            raise NoRoom(f"{self.name}: no room for the fixture and the block")
        return [PoseGoal([block], [planar_pose(bench, fixture)], reward=1.0)]
