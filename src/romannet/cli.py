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

    evaluate = commands.add_parser(
        "evaluate",
        help="score a policy on a task with the paper's metrics",
        description="Run --runs trials per case (the arrangements: every case of the file, one after the other), "
        "print the metrics table and write metrics.json, trials.jsonl and config.json to --out.",
    )
    _add_task_options(evaluate)
    evaluate.add_argument("--policy", required=True, help="random or oracle")
    evaluate.add_argument("--runs", type=int, default=30, help="trials per case (default 30, as the paper)")
    evaluate.add_argument("--case", help="only this case of the arrangement file")
    evaluate.add_argument("--seed", type=int, default=0, help="seed of the first trial; trial k uses seed + k")
    evaluate.add_argument("--out", type=Path, help="output folder (default out/evaluate/TASK-POLICY)")
    evaluate.add_argument("--json", action="store_true", help="print the metrics JSON on stdout and nothing else")
    _add_config_options(evaluate)
    evaluate.set_defaults(handler=_evaluate)

    show = commands.add_parser(
        "show",
        help="watch one episode of a policy as a GIF or MP4",
        description="Run one trial and write it as the camera sees it beside the height map, each action drawn.",
    )
    _add_task_options(show)
    show.add_argument("--policy", required=True, help="random or oracle")
    show.add_argument("--case", help="challenging arrangements: the case (default: the first)")
    show.add_argument("--seed", type=int, default=0, help="the trial's seed (default 0)")
    show.add_argument("--fps", type=float, default=1.5, help="frames per second (default 1.5)")
    show.add_argument("--out", type=Path, required=True, help="episode.gif or episode.mp4")
    _add_config_options(show)
    show.set_defaults(handler=_show)
    return parser


def _show(args: argparse.Namespace) -> None:
    from romannet.config import load_config
    from romannet.envs.policies import make_scripted_policy
    from romannet.evaluation.episodes import record_episode, write_video

    if args.out.suffix.lower() not in (".gif", ".mp4"):
        raise RomannetError(f"{args.out}: the episode must be written as .gif or .mp4")
    config = load_config(args.preset, args.overrides)
    env = _make_env(args, config)
    policy = make_scripted_policy(args.policy, env)
    case = args.case
    if args.task == "challenging-arrangements" and case is None:
        case = env.task.cases[0].name
    frames = record_episode(env, policy, args.seed, case)
    env.close()
    write_video(frames, args.out, args.fps)
    print(f"{len(frames) - 2} actions, written to {args.out}")


def _add_task_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", required=True, help="clutter-removal, challenging-arrangements or block-stacking")
    parser.add_argument("--objects", type=int, help="clutter removal: blocks dropped (default 10)")
    parser.add_argument("--goal-height", type=int, help="block stacking: goal stack height, 2 to 5 (default 4)")
    parser.add_argument("--cases", type=Path, help="challenging arrangements: an arrangement file (default: the 11)")


def _make_env(args: argparse.Namespace, config):
    from romannet.envs import ManipulationEnv
    from romannet.tasks import make_task

    options = {"clutter-removal": {"objects": args.objects}, "block-stacking": {"goal_height": args.goal_height},
               "challenging-arrangements": {"cases": args.cases}}.get(args.task, {})
    given = {"--objects": args.objects, "--goal-height": args.goal_height, "--cases": args.cases}
    for flag, value in given.items():
        if value is not None and flag.lstrip("-").replace("-", "_") not in options:
            raise RomannetError(f"{flag} does not apply to task '{args.task}'")
    task = make_task(args.task, **options)
    return ManipulationEnv(task, sim=config.sim, rotations=config.env.rotations)


def _evaluate(args: argparse.Namespace) -> None:
    from romannet.config import load_config
    from romannet.envs.policies import make_scripted_policy
    from romannet.evaluation.harness import evaluate, trial_plan
    from romannet.evaluation.metrics import format_table, summarise
    from romannet.typed_config import save_json

    if args.runs < 1:
        raise RomannetError(f"--runs must be >= 1, got {args.runs}")
    config = load_config(args.preset, args.overrides)
    env = _make_env(args, config)
    policy = make_scripted_policy(args.policy, env)
    if args.case is not None and args.task != "challenging-arrangements":
        raise RomannetError("--case applies to challenging-arrangements only")
    if args.task == "challenging-arrangements":
        from romannet.sim.arrangements import find_case

        cases = [find_case(env.task.cases, args.case).name] if args.case else [c.name for c in env.task.cases]
    else:
        cases = [None]
    out = args.out or Path("out") / "evaluate" / f"{args.task}-{args.policy}"
    out.mkdir(parents=True, exist_ok=True)
    trials_path = out / "trials.jsonl"
    trials_path.unlink(missing_ok=True)
    save_json(config, out / "config.json")
    plan = trial_plan(cases, args.runs, args.seed)
    with _progress(len(plan), f"{args.task} / {args.policy}", quiet=args.json) as advance:
        records = evaluate(env, policy, args.policy, plan, trials_path, on_trial=lambda _: advance())
    env.close()
    summary = summarise(records, env.task.name, args.policy)
    (out / "metrics.json").write_text(json.dumps(summary, indent=2) + "\n")
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_table(summary))
        print(f"written to {out}")


class _progress:
    """A progress bar with rate and ETA on stderr (silent with ``quiet``); yields an ``advance()``."""

    def __init__(self, total: int, title: str, quiet: bool) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.progress = Progress(
            TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[rate]}"), TimeRemainingColumn(),
            console=Console(stderr=True), disable=quiet, transient=False,
        )
        self.total, self.title = total, title

    def __enter__(self):
        import time

        self.progress.start()
        task = self.progress.add_task(self.title, total=self.total, rate="")
        started = time.perf_counter()

        def advance() -> None:
            self.progress.advance(task)
            done = self.progress.tasks[0].completed
            self.progress.update(task, rate=f"{done / (time.perf_counter() - started) * 60:.1f} trials/min")

        return advance

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()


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
