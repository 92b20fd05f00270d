"""The simulated workbench: PyBullet scene, blocks, camera and height maps, grippers and motion primitives."""

#: The paper's three motion primitives, in the order every layer uses (action indices, networks, records).
PRIMITIVES: tuple[str, ...] = ("push", "pick", "place")
