"""The ``romannet`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from romannet import __version__
from romannet.errors import RomannetError


def _add_config_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default="cpu", help="configuration preset: cpu, paper, or a .toml file")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override one configuration key, e.g. --set sim.camera.depth_noise_std=0.001 (repeatable)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="romannet",
        description="PAC-RoManNet: multi-step robotic manipulation learned from top-down RGB-D images.",
    )
    parser.add_argument("--version", action="version", version=f"romannet {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    render = commands.add_parser(
        "render",
        help="spawn a scene headless and write what the robot sees",
        description="Spawn random clutter (--objects) or an arrangement case (--cases/--case) and write "
        "color.png, heightmap.npy, camera.png, camera_depth.npy, scene.json and config.json to --out.",
    )
    source = render.add_mutually_exclusive_group()
    source.add_argument("--objects", type=int, default=10, help="number of random blocks to drop (default 10)")
    source.add_argument("--cases", type=Path, help="an arrangement file (romannet-arrangements/1)")
    render.add_argument("--case", help="name of the case in --cases (default: the first)")
    render.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    render.add_argument("--out", type=Path, required=True, help="output folder")
    _add_config_options(render)
    render.set_defaults(handler=_render)
    return parser


def _render(args: argparse.Namespace) -> None:
    import imageio.v3 as iio
    import numpy as np

    from romannet.config import load_config
    from romannet.sim.arrangements import find_case, load_arrangements
    from romannet.sim.workbench import Workbench
    from romannet.typed_config import save_json

    config = load_config(args.preset, args.overrides)
    if args.case is not None and args.cases is None:
        raise RomannetError("--case needs --cases FILE")
    if args.cases is None and args.objects < 0:
        raise RomannetError(f"--objects must be >= 0, got {args.objects}")
    case = None
    if args.cases is not None:
        cases = load_arrangements(args.cases)
        case = find_case(cases, args.case) if args.case else cases[0]
    with Workbench(config.sim, seed=args.seed) as bench:
        if case is not None:
            bench.load_case(case)
        else:
            bench.drop_random(args.objects)
        observation = bench.observe()
        scene = bench.describe()
    if case is not None:
        scene["case"] = {"name": case.name, "description": case.description, "file": str(args.cases)}
    args.out.mkdir(parents=True, exist_ok=True)
    iio.imwrite(args.out / "color.png", observation.color)
    np.save(args.out / "heightmap.npy", observation.height)
    iio.imwrite(args.out / "camera.png", observation.camera.color)
    np.save(args.out / "camera_depth.npy", observation.camera.depth)
    (args.out / "scene.json").write_text(json.dumps(scene, indent=2) + "\n")
    save_json(config, args.out / "config.json")
    count = len(scene["objects"])
    print(f"rendered {count} objects, heightmap {observation.height.shape[0]} x {observation.height.shape[1]} "
          f"at {config.sim.heightmap.resolution} m, to {args.out}")


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        args.handler(args)
    except RomannetError as exc:
        print(f"romannet: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("romannet: interrupted", file=sys.stderr)
        return 130
    return 0
