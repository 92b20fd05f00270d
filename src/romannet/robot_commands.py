"""``romannet robot ...``: calibrate the camera, record a session, run a policy (or dry-run it) and train on a
robot, or on its simulated stand-in (``--arm sim --camera sim``) through the same code.

At the command line's level: it builds the backends, the bench and the environment, and uses the learning and
evaluation layers (and the command line's folder rules) as ``romannet train`` and ``romannet evaluate`` do.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from romannet import cli
from romannet.errors import RomannetError

if TYPE_CHECKING:  # the parser imports nothing heavy: the commands import these when they run
    from romannet.config import RunConfig
    from romannet.envs.manipulation import ManipulationEnv
    from romannet.robot.arm import Arm
    from romannet.robot.bench import RobotBench
    from romannet.robot.calibration import Calibration
    from romannet.robot.camera import CameraBackend
    from romannet.robot.config import RobotConfig
    from romannet.robot.simulated import SimWorld

#: The tasks that run on a robot (``Task.on_robot``; the parser does not import the tasks).
ROBOT_TASKS = ("bin-picking",)
#: The configuration key each of ``robot train``'s own flags sets.
TRAIN_FLAG_KEYS = {"method": "learning.method", "iterations": "learning.iterations", "seed": "learning.seed"}
#: What ``robot run`` writes into its folder: the decisions and actions, one JSON row each, and their frames.
ACTIONS_NAME = "actions.jsonl"
RUN_FILES = ("config.json", ACTIONS_NAME, "frames")
_ROBOT_RUN = "a robot run"


def add_robot_commands(commands: Any) -> None:
    """``romannet robot calibrate | record | run | train``."""
    robot = commands.add_parser(
        "robot", help="a real robot (a UR arm, a RealSense camera) or its simulated stand-in",
        description="Calibrate the camera, record sessions, run and train policies on a robot described by a "
        "robot.toml (--config; default: the simulated robot's settings). --arm sim --camera sim runs everything "
        "in the simulation through the code the real backends use.")
    commands_of_robot = robot.add_subparsers(dest="robot_command", metavar="COMMAND", required=True)

    calibrate = commands_of_robot.add_parser(
        "calibrate", help="the camera's pose in the robot's base frame, from an ArUco marker on the tool",
        description="Move the tool, with the ArUco marker of robot.toml's [calibration] fixed on it facing the "
        "camera, over a grid in the workspace; solve the camera's pose in the base frame and the depth scale; "
        "refuse a bad calibration (too few detections, a residual above the bound) and write a good one.")
    _add_robot_options(calibrate, cameras=("realsense", "sim"))
    calibrate.add_argument("--out", type=Path,
                           help="the calibration file (default: robot.toml's camera.calibration)")
    cli._add_config_options(calibrate)
    calibrate.set_defaults(handler=_calibrate)

    record = commands_of_robot.add_parser(
        "record", help="record a session of camera frames, to dry-run policies on later",
        description="Write --frames frames of the camera into a session folder (colour PNG, depth in metres as "
        ".npy, intrinsics and pose in session.json). The simulated camera lays out a new scene of --task for each.")
    _add_robot_options(record, cameras=("realsense", "sim"), arm=False)
    _add_task_option(record)
    record.add_argument("--frames", type=int, default=10, help="frames to record (default 10)")
    record.add_argument("--every", type=float, default=0.0,
                        help="seconds between two frames, to change the scene by hand (default 0)")
    record.add_argument("--seed", type=int, default=0, help="the simulated scenes' first seed (default 0)")
    record.add_argument("--out", type=Path, required=True, help="the session folder (new)")
    cli._add_config_options(record)
    record.set_defaults(handler=_record)

    run = commands_of_robot.add_parser(
        "run", help="run a policy on the robot, or decide and draw without moving (--dry-run)",
        description="Run --runs trials of the task with the policy, each action drawn on the map it was chosen "
        "from (frames/) and logged (actions.jsonl) in --out. --dry-run connects no arm: it decides on live or "
        "recorded frames (--camera recorded --session DIR) and draws the chosen actions, moving nothing.")
    _add_robot_options(run, cameras=("realsense", "recorded", "sim"))
    _add_task_option(run)
    run.add_argument("--policy", required=True, help="random, pretrained:NAME, or a training run's folder (greedy)")
    run.add_argument("--dry-run", action="store_true", help="move nothing: decide and draw only (default: off)")
    run.add_argument("--steps", type=int,
                     help="with --dry-run: decisions (default: every frame of a session, else 1)")
    run.add_argument("--runs", type=int, default=1, help="trials (default 1)")
    run.add_argument("--session", type=Path, help="--camera recorded: the session folder (default: robot.toml's "
                     "camera.session)")
    run.add_argument("--seed", type=int, default=0, help="the first trial's seed (default 0)")
    run.add_argument("--out", type=Path, help="output folder (default out/robot/TASK-POLICY)")
    run.add_argument("--overwrite", action="store_true",
                     help="replace what --out holds of an earlier robot run (default: off)")
    cli._add_device_option(run)
    cli._add_config_options(run)
    run.set_defaults(handler=_run)

    train = commands_of_robot.add_parser(
        "train", help="train PAC-RoManNet on the robot by trial and error",
        description="Train on the robot as romannet train does in the simulation: config.json, log.jsonl, "
        "TensorBoard scalars and checkpoints in --out. A protective stop or a lost connection fails the action and "
        "stops the run with a checkpoint, as Ctrl-C does; --resume continues after it, from the scene as it is. "
        + cli.OUT_RULE)
    _add_robot_options(train, cameras=("realsense", "sim"))
    _add_task_option(train)
    train.add_argument("--method", choices=["baseline", "tpg", "pac-romannet"],
                       help="baseline, tpg or pac-romannet (default), as romannet train")
    train.add_argument("--iterations", type=int, help="total training iterations (default: the preset's)")
    train.add_argument("--seed", type=int, help="random seed (default 0)")
    train.add_argument("--out", type=Path, help="run folder (default runs/robot-TASK-METHOD-seedS)")
    cli._add_folder_options(train, "continue the run in --out from its last checkpoint", "a run")
    cli._add_device_option(train)
    cli._add_config_options(train)
    train.set_defaults(handler=_train)


def _add_robot_options(parser: argparse.ArgumentParser, cameras: Sequence[str], arm: bool = True) -> None:
    parser.add_argument("--config", type=Path,
                        help="the robot's robot.toml (default: the simulated robot's settings)")
    if arm:
        parser.add_argument("--arm", choices=["ur", "sim"], help="the arm backend (default: robot.toml's arm.backend)")
    parser.add_argument("--camera", choices=list(cameras),
                        help="the camera backend (default: robot.toml's camera.backend)")


def _add_task_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", default=ROBOT_TASKS[0], choices=ROBOT_TASKS,
                        help=f"the task (default {ROBOT_TASKS[0]}: the paper's real-world bin picking)")
    parser.add_argument("--objects", type=int, help="the items in the bins (default 10)")


# -- the commands ---------------------------------------------------------------------------------------------------


def _calibrate(args: argparse.Namespace) -> None:
    from romannet.config import load_config
    from romannet.files import check_writable_folder
    from romannet.progress import ProgressBar
    from romannet.robot.calibration import collect, grid_poses, marker_cells, save_calibration, solve

    robot = _robot_config(args)
    name = robot.camera.calibration
    out = args.out or (Path(name) if name else None)
    if out is None:
        raise RomannetError("give --out FILE, or name the calibration file in robot.toml's camera.calibration")
    check_writable_folder(out.parent)
    cells = marker_cells(robot.calibration)  # before anything moves: OpenCV and the dictionary are there
    config = load_config(args.preset or "cpu", args.overrides)
    with _robot_bench(args, robot, config, move=True, calibrated=False) as (bench, world):
        if world is not None:
            world.mount_marker(cells, robot.calibration.marker_size, robot.calibration.marker_offset)
        bench.start()
        with ProgressBar("calibration", len(grid_poses(robot)), unit="positions") as bar:
            detections, positions, intrinsics = collect(bench.arm, bench.camera, robot,
                                                        on_position=lambda _index, _seen: bar.update())
        camera = bench.camera.name
    calibration = solve(detections, positions, intrinsics, robot.calibration)
    save_calibration(calibration, out, intrinsics, camera)
    position = ", ".join(f"{v:.4f}" for v in calibration.camera_to_base[:3, 3])
    print(f"camera at ({position}) m in the base frame, from {calibration.detections} of {positions} positions: "
          f"residual {calibration.residual_mm:.2f} mm RMS (worst {calibration.worst_mm:.2f} mm), depth scale "
          f"{calibration.depth_scale:.4f}; written to {out}")


def _record(args: argparse.Namespace) -> None:
    from romannet.files import locked_folder
    from romannet.robot.session import record_session

    robot = _robot_config(args)
    config = _config(args)
    with locked_folder(args.out, args.command_line), _robot_bench(args, robot, config, move=False,
                                                                  seed=args.seed) as (bench, world):
        def between(index: int) -> None:
            if index == 0:
                return
            if world is not None:  # a new scene for each simulated frame
                world.bench.reset(args.seed + index)
                _lay_out(world, config)
            time.sleep(args.every)

        written = record_session(bench.camera, args.out, args.frames, between)
    print(f"{written} frames recorded into {args.out}")


def _run(args: argparse.Namespace) -> None:
    from romannet.evaluation.factory import make_policy, policy_label
    from romannet.files import locked_folder, present, remove_entries

    if args.policy == "oracle":
        raise RomannetError("--policy oracle reads the simulator's state, which a robot has not: give random, "
                            "pretrained:NAME or a training run's folder")
    if args.steps is not None and not args.dry_run:
        raise RomannetError("--steps is for --dry-run; a run on the robot goes by --runs")
    config = _config(args, cli._policy_base(args.policy))
    robot = _robot_config(args)
    device = cli._device(args)
    suffix = "-dry-run" if args.dry_run else ""
    out = args.out or Path("out") / "robot" / f"{config.task.name}-{policy_label(args.policy)}{suffix}"
    with locked_folder(out, args.command_line):
        cli._check_kind(out, _ROBOT_RUN)
        earlier = present(out, RUN_FILES[1:])
        if earlier and not args.overwrite:
            raise RomannetError(f"{out} already holds a robot run ({', '.join(earlier)}): pass --overwrite to "
                                "replace it, or another --out")
        remove_entries(out, RUN_FILES)
        with _robot_bench(args, robot, config, move=not args.dry_run, seed=args.seed) as (bench, _world):
            env = _environment(config, bench)
            policy = make_policy(args.policy, env, config, device)
            cli._save_config(config, out / "config.json", args, device=device)
            recorder = _Recorder(out)
            if args.dry_run:
                _dry_run(env, policy, recorder, args.steps, args.seed)
            else:
                bench.start()
                _trials(env, policy, recorder, args.runs, args.seed)
    print(f"{recorder.count} {'decisions' if args.dry_run else 'actions'} drawn into {out / 'frames'}, logged in "
          f"{out / ACTIONS_NAME}")


def _train(args: argparse.Namespace) -> None:
    from romannet.learning.robot_training import RobotTrainer
    from romannet.learning.runs import train_with_progress
    from romannet.progress import Status

    config = _training_config(args)
    robot = _robot_config(args)
    device = cli._device(args)
    learning = config.learning
    out = args.out or Path("runs") / f"robot-{config.task.name}-{learning.method}-seed{learning.seed}"
    with cli._run_folder(out, args), _robot_bench(args, robot, config, move=True, seed=learning.seed) as (bench, _):
        bench.start()
        env = _environment(config, bench)
        trainer = RobotTrainer(env, config.model, learning, out, device)
        if args.resume:
            with Status("resuming from the last checkpoint"):
                trainer.resume()  # refuses a checkpoint of another model before anything is written
        cli._start_run(config, out, args, device)
        train_with_progress(trainer, learning.iterations, out, None, cli._hparams(config))
    if trainer.stopped is not None:
        raise RomannetError(f"the arm stopped at iteration {trainer.iteration} ({trainer.stopped}): the run is "
                            f"checkpointed in {out}; clear the stop, then continue with --resume")
    state = "stopped (Ctrl-C); resume with --resume" if trainer.interrupted else "finished"
    print(f"{state} at iteration {trainer.iteration} of {learning.iterations}; run in {out}")


# -- configuration, backends, bench -------------------------------------------------------------------------------


def _robot_config(args: argparse.Namespace) -> RobotConfig:
    from romannet.robot.config import load_robot_config

    return load_robot_config(args.config)


def _config(args: argparse.Namespace, base: str | None = None, then: Sequence[tuple[str, Any]] = ()) -> RunConfig:
    """The preset (or a policy's saved configuration) with the task flags, --set, then ``then``."""
    from romannet.config import default_preset, load_config

    task: list[tuple[str, Any]] = [("task.name", args.task)]
    if args.objects is not None:
        task.append(("task.objects", args.objects))
    return load_config(base or args.preset or default_preset(args.task), [*task, *args.overrides, *then])


def _training_config(args: argparse.Namespace) -> RunConfig:
    """With --resume the run's saved configuration with the command's own flags, then --set; else the preset with
    the task flags, --set, then the command's own flags."""
    from romannet.config import load_config
    from romannet.learning.checkpoint import has_checkpoint

    flags = cli._flag_values(args, TRAIN_FLAG_KEYS)
    if not args.resume:
        return _config(args, then=flags)
    if args.out is None or not has_checkpoint(args.out):
        raise RomannetError(f"--resume: no checkpoint in {args.out} to resume from")
    return load_config(str(args.out / "config.json"), [*flags, *args.overrides])


def _backends(args: argparse.Namespace, robot: RobotConfig, move: bool) -> tuple[str | None, str]:
    """The arm (None: none is connected) and camera backends the command line and robot.toml name, checked to go
    together."""
    arm = (getattr(args, "arm", None) or robot.arm.backend) if move else None
    camera = args.camera or robot.camera.backend
    if arm is not None and camera == "recorded":
        raise RomannetError("--camera recorded plays frames that no arm can change: it needs --dry-run")
    if arm is not None and (arm == "sim") != (camera == "sim"):
        raise RomannetError(f"--arm {arm} with --camera {camera}: the simulated arm and camera share their world, "
                            "so use both or neither")
    return arm, camera


@contextmanager
def _robot_bench(args: argparse.Namespace, robot: RobotConfig, config: RunConfig, move: bool,
                 calibrated: bool = True, seed: int = 0) -> Iterator[tuple[RobotBench, SimWorld | None]]:
    """The bench of the backends the command asks for (``move``: with an arm; ``calibrated``: the camera with its
    calibration file) and the simulated world they share (None for the real ones), closed at the end. The simulated
    world is laid out as a trial of ``config.task`` (for a calibration, which ``calibrated`` off means, it stays an
    empty table)."""
    from romannet.robot.bench import RobotBench
    from romannet.robot.calibration import load_calibration

    arm_kind, camera_kind = _backends(args, robot, move)
    if calibrated and camera_kind == "realsense" and not robot.camera.calibration:
        raise RomannetError("robot.toml names no camera.calibration: the camera's pose is needed for the maps "
                            "(romannet robot calibrate writes it)")
    calibration = (load_calibration(Path(robot.camera.calibration))
                   if calibrated and robot.camera.calibration and camera_kind != "recorded" else None)
    with ExitStack() as stack:
        world = None
        if camera_kind == "sim":
            from romannet.robot.simulated import SimWorld

            world = SimWorld(robot, config.sim, seed)
            stack.callback(world.close)
            if calibrated:
                _lay_out(world, config)
        camera = _camera(camera_kind, robot, world, calibration, getattr(args, "session", None))
        stack.callback(camera.close)
        arm = None
        if arm_kind is not None:
            arm = _arm(arm_kind, robot, world)
            stack.callback(arm.close)
        yield RobotBench(robot, config.sim.heightmap, camera, arm), world


def _lay_out(world: SimWorld, config: RunConfig) -> None:
    """The simulated world laid out as a trial of the task's (its reset on the simulated workbench)."""
    from romannet.tasks import make_task

    make_task(config.task.name, **config.task.options()).reset(world.bench)


def _camera(kind: str, robot: RobotConfig, world: SimWorld | None, calibration: Calibration | None,
            session: Path | None) -> CameraBackend:
    if kind == "sim":
        from romannet.robot.simulated import SimCamera

        return SimCamera(world, calibration)
    if kind == "recorded":
        from romannet.robot.session import RecordedCamera

        folder = session or (Path(robot.camera.session) if robot.camera.session else None)
        if folder is None:
            raise RomannetError("--camera recorded needs --session DIR (or robot.toml's camera.session)")
        return RecordedCamera(folder)
    from romannet.robot.realsense import RealSenseCamera

    return RealSenseCamera(robot.camera, calibration)


def _arm(kind: str, robot: RobotConfig, world: SimWorld | None) -> Arm:
    if kind == "sim":
        from romannet.robot.simulated import SimArm

        return SimArm(world, robot)
    from romannet.robot.ur import URArm

    return URArm(robot.arm, robot.tool)


def _environment(config: RunConfig, bench: RobotBench) -> ManipulationEnv:
    """The task's environment on the robot's bench; a task that needs the simulator's state is refused."""
    from romannet.envs.manipulation import ManipulationEnv
    from romannet.tasks import make_task

    task = make_task(config.task.name, **config.task.options())
    if not task.on_robot:
        raise RomannetError(f"task '{task.name}' judges from the simulator's state, which a robot has not (the tasks "
                            f"that run on a robot: {', '.join(ROBOT_TASKS)})")
    return ManipulationEnv(task, bench=bench, rotations=config.env.rotations, pick_span=config.env.pick_span)


# -- robot run's decisions and actions ----------------------------------------------------------------------------


class _Recorder:
    """A robot run's frames (``frames/NNNNNN.png``: the camera beside the height map, the action drawn over the Q
    map it was chosen from) and its log (``actions.jsonl``, one row per decision or action)."""

    def __init__(self, out: Path) -> None:
        self.frames, self.log = out / "frames", out / ACTIONS_NAME
        self.frames.mkdir(parents=True, exist_ok=True)
        self.count = 0

    def add(self, env: ManipulationEnv, camera: Any, observation: dict[str, Any], policy: Any, action: Any,
            row: dict[str, Any], caption: str) -> None:
        import imageio.v3 as iio
        import numpy as np

        from romannet.evaluation.episodes import compose_frame, draw_action, height_panel, overlay_q

        height = observation["height"]
        panel = height_panel(height)
        q_maps = getattr(policy, "last_q", None)
        if q_maps:
            panel = overlay_q(panel, np.asarray(q_maps[action.primitive][action.rotation]))
        draw_action(panel, height.shape[0], env.action_grid.grid.resolution, action.row, action.col, row["theta"],
                    action.primitive, bool(row.get("X")))
        iio.imwrite(self.frames / f"{self.count:06d}.png", compose_frame(camera, panel, caption))
        with self.log.open("a") as handle:
            handle.write(json.dumps(row) + "\n")
        self.count += 1


def _decision(env: ManipulationEnv, policy: Any, observation: dict[str, Any], info: dict[str, Any]) -> tuple:
    """The policy's action on ``observation``, its pose and the camera's frame it was decided on."""
    from romannet.sim.actions import PixelAction

    action = PixelAction.of(policy.act(observation, info))
    x, y, theta = env.action_grid.pose(action)
    row = {"primitive": action.primitive, "rotation": action.rotation, "row": action.row, "col": action.col,
           "x": x, "y": y, "theta": theta}
    return action, row, env.bench.observe().camera.color


def _dry_run(env: ManipulationEnv, policy: Any, recorder: _Recorder, steps: int | None, seed: int) -> None:
    """Decide on fresh frames and draw, moving nothing: each decision a trial's first (nothing was done before)."""
    from romannet.robot.session import RecordedCamera, SessionEnded

    limit = steps if steps is not None else (None if isinstance(env.bench.camera, RecordedCamera) else 1)
    step = 0
    while limit is None or step < limit:
        try:
            observation, info = env.reset(seed=seed + step)  # a new frame
        except SessionEnded:
            break
        policy.reset(seed + step)
        action, row, camera = _decision(env, policy, observation, info)
        recorder.add(env, camera, observation, policy, action, {"decision": step, **row},
                     f"dry run {step}: {action.primitive} r={action.rotation} at ({row['x']:.3f}, {row['y']:.3f}) m, "
                     "not executed")
        step += 1


def _trials(env: ManipulationEnv, policy: Any, recorder: _Recorder, runs: int, seed: int) -> None:
    """``runs`` trials on the robot, every action drawn and logged; an arm that stops ends the run in one line."""
    for trial in range(runs):
        observation, info = env.reset(seed=seed + trial)
        policy.reset(seed + trial)
        step, ended = 0, False
        while not ended:
            action, row, camera = _decision(env, policy, observation, info)
            seen = observation
            observation, _, terminated, truncated, info = env.step(action)
            ended = terminated or truncated
            row = {"trial": trial, "step": step, **row, "X": info["sub_task_success"], "P": info["progress"],
                   "outcome": info["outcome"], "done": bool(terminated)}
            where = f"trial {trial} step {step}: {action.primitive}"
            recorder.add(env, camera, seen, policy, action, row,
                         f"{where} r={action.rotation}  X={int(row['X'])}  P={row['P']:.2f}  {row['outcome']}")
            if row["outcome"].startswith("refused: "):  # the safety envelope's: said at once, the run goes on
                print(f"{where} {row['outcome']}", file=sys.stderr)
            stopped = env.bench.stopped
            if stopped is not None:
                raise RomannetError(f"the arm stopped at trial {trial}, action {step} ({stopped}): the actions so far "
                                    f"are in {recorder.log}")
            step += 1
