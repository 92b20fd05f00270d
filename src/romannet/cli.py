"""The ``romannet`` command line."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from romannet import __version__
from romannet.errors import RomannetError

if TYPE_CHECKING:  # the command line imports its heavy modules when a command runs
    import torch

    from romannet.config import RunConfig

#: The configuration key each flag sets (argparse dest -> dotted key), in one table: the task flags ("task", of
#: every command that runs a task) and each command's own flags. A flag left out sets nothing; a path is set as its
#: text. The task flags come before --set, a command's own after it (before it with --resume, which keeps the run's
#: task). train-demos's "learner" is no flag: the command sets it.
FLAG_KEYS: dict[str, dict[str, str]] = {
    "task": {"task": "task.name", "objects": "task.objects", "goal_height": "task.goal_height", "cases": "task.cases"},
    "train": {"method": "learning.method", "use_prev_q": "model.use_prev_q", "iterations": "learning.iterations",
              "seed": "learning.seed", "actors": "learning.actors", "publish_every": "learning.publish_every"},
    "train-demos": {"learner": "learner", "imitation_learner": "imitation.learner", "demos": "imitation.demos",
                    "data": "imitation.data", "iterations": "imitation.iterations", "seed": "imitation.seed"},
}
#: Every task, as --task's help lists them (romannet.tasks.TASKS, which the parser does not import: it loads PyBullet).
TASK_NAMES = ("clutter-removal", "challenging-arrangements", "block-stacking", "bin-picking", "place-red-in-green",
              "stack-block-pyramid", "align-box-corner", "block-insertion", "palletizing-boxes", "towers-of-hanoi",
              "sweeping-piles", "packing-boxes", "assembling-kits", "manipulating-rope")
#: The task flags that apply to one task only.
TASK_FLAG_TASKS = {"objects": "clutter-removal", "goal_height": "block-stacking", "cases": "challenging-arrangements"}
#: The least value of each count flag (argparse dest), of whichever commands have it; checked before anything else.
FLAG_MINIMA = {"iterations": 1, "seed": 0, "runs": 1, "seed_step": 1, "episodes": 1, "workers": 1, "demos": 1,
               "actors": 1, "publish_every": 1, "eval_every": 1, "eval_runs": 1, "checkpoint": 0}
#: What marks each kind of output folder (besides its config.json); a command refuses a folder of another kind.
FOLDER_KINDS = {"a training run": ("log.jsonl", "checkpoints", "tensorboard"),
                "an evaluation": ("trials.jsonl", "metrics.json"), "demonstrations": ("index.json",),
                "a rendered scene": ("scene.json", "heightmap.npy")}
#: Trials of each periodic evaluation during training (``train --eval-every``) unless --eval-runs says.
EVAL_RUNS = 10
#: How the folder rules read in each command's --help.
OUT_RULE = ("A folder is used by one command at a time (a second one is refused, naming the first); a fresh run "
            "into a folder that holds one is refused unless --resume continues it or --overwrite replaces it.")


def _add_gui_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--gui", action="store_true",
                        help="watch the simulation in PyBullet's own viewer (needs a display; default: headless)")


def _add_device_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--device", default="auto",
        help="where the networks run: auto (CUDA if available, else the CPU), cpu, cuda, cuda:N or mps; a property "
        "of this command, recorded (asked and used) in config.json's provenance, never inherited from a run's "
        "config.json; Ray workers and actors ask for a share of the cluster's GPUs (default: auto)")


def _device(args: argparse.Namespace) -> torch.device:
    """The device --device names on this machine (torch.device), or a one-line error before any work."""
    from romannet.devices import resolve_device

    return resolve_device(args.device)


def _add_config_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", help="configuration preset: cpu or paper (the paper's tasks), ravens-cpu or "
                        "ravens (the Ravens tasks), or a .toml file (default: the task's CPU preset)")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override one configuration key, e.g. --set sim.camera.depth_noise_std=0.001 (repeatable; default: "
        "none, the preset as it stands)",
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
    source.add_argument("--cases", type=Path,
                        help="an arrangement file (romannet-arrangements/1; default: none, random blocks)")
    render.add_argument("--case", help="name of the case in --cases (default: the first)")
    render.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    render.add_argument("--out", type=Path, required=True, help="output folder")
    _add_gui_option(render)
    _add_config_options(render)
    render.set_defaults(handler=_render)

    evaluate = commands.add_parser(
        "evaluate",
        help="score a policy on a task with the paper's metrics",
        description="Run --runs trials per case (the arrangements: every case of the file, one after the other), "
        "print the metrics table and write metrics.json, trials.jsonl and config.json to --out. " + OUT_RULE
        + " The default folder (no --out) is replaced as it stands.",
    )
    _add_task_options(evaluate)
    evaluate.add_argument("--policy", required=True,
                          help="random, oracle, pretrained:NAME, or a training run's folder (greedy)")
    evaluate.add_argument("--checkpoint", type=int, metavar="N",
                          help="with a training run's folder as --policy: the weights of its checkpoint of iteration "
                          "N, one the run kept (its latest ones, or imitation.keep_at's); its trials are named "
                          "RUN-itN (default: the latest checkpoint, its trials named RUN)")
    evaluate.add_argument("--runs", type=int, default=30, help="trials per case (default 30, as the paper)")
    evaluate.add_argument("--case", help="only this case of the arrangement file (default: every case)")
    evaluate.add_argument("--seed", type=int, default=0,
                          help="seed of the first trial; trial k uses seed + k * step (default 0)")
    evaluate.add_argument("--split", choices=["train", "test"], default="train",
                          help="the task's training or test variant (assembling-kits: test shapes are unseen; "
                          "default train)")
    evaluate.add_argument("--seed-step", type=int, default=1,
                          help="seed stride (default 1; --seed 1 --seed-step 2 runs the odd seeds, Ravens' test split)")
    evaluate.add_argument("--out", type=Path, help="output folder (default out/evaluate/TASK-POLICY, which a fresh "
                          "evaluation replaces; an --out that holds an evaluation needs --resume or --overwrite)")
    evaluate.add_argument("--json", action="store_true",
                          help="print the metrics JSON on stdout and nothing else (default: the table)")
    _add_folder_options(evaluate, "continue the evaluation in --out: keep its finished trials and run the others (the "
                        "same configuration and policy; start afresh after changing the policy or the code)",
                        "an evaluation")
    _add_worker_options(evaluate, "trials")
    _add_device_option(evaluate)
    _add_gui_option(evaluate)
    _add_config_options(evaluate)
    evaluate.set_defaults(handler=_evaluate)

    show = commands.add_parser(
        "show",
        help="watch one episode of a policy as a GIF or MP4",
        description="Run one trial and write it as the camera sees it beside the height map, each action drawn.",
    )
    _add_task_options(show)
    show.add_argument("--policy", required=True,
                      help="random, oracle, pretrained:NAME, or a training run's folder (greedy)")
    show.add_argument("--case", help="challenging arrangements: the case (default: the first)")
    show.add_argument("--seed", type=int, default=0, help="the trial's seed (default 0)")
    show.add_argument("--fps", type=float, default=1.5, help="frames per second (default 1.5)")
    show.add_argument("--out", type=Path, required=True, help="episode.gif or episode.mp4")
    _add_device_option(show)
    _add_gui_option(show)
    _add_config_options(show)
    show.set_defaults(handler=_show)

    train = commands.add_parser(
        "train",
        help="train PAC-RoManNet (or an ablation) by trial and error",
        description="Train on a task; writes config.json, log.jsonl, TensorBoard scalars and checkpoints to --out. "
        "Ctrl-C saves a checkpoint and stops; --resume continues exactly where the run stopped. " + OUT_RULE,
    )
    _add_task_options(train)
    train.add_argument("--method", choices=["baseline", "tpg", "pac-romannet"],
                       help="baseline: reward X + decaying epsilon-greedy; tpg: TPG reward + epsilon-greedy; "
                       "pac-romannet: TPG + LAE (default)")
    train.add_argument("--no-prev-q", dest="use_prev_q", action="store_false", default=None,
                       help="RoManNet: no previous-action Q input (default: with it, PAC-RoManNet)")
    train.add_argument("--iterations", type=int, help="total training iterations (default: the preset's)")
    train.add_argument("--seed", type=int, help="random seed (default 0)")
    train.add_argument("--out", type=Path, help="run folder (default runs/TASK-METHOD-seedS)")
    _add_folder_options(train, "continue the run in --out from its last checkpoint", "a run")
    train.add_argument("--actors", type=int,
                       help="collect experience in N Ray actor processes, each with its own simulator, for one "
                       "learner (Ape-X style; --resume then continues, not exactly; default 1: one process, no Ray)")
    train.add_argument("--publish-every", type=int,
                       help="with --actors: learning steps between two weight publications to the actors (default 10)")
    train.add_argument("--ray-address", help="with --actors: join this Ray cluster (host:port) instead of a local one "
                       "(default: a local one)")
    train.add_argument("--eval-every", type=int,
                       help="every N iterations, run the greedy policy of the current weights on --eval-runs trials "
                       "of seeds 2000000000, 2000000001, ... (apart from training's and from evaluate's 0, 1, ...) "
                       "and log completion, pick success and action efficiency to evaluations.jsonl and TensorBoard "
                       "(eval/...); training goes on exactly as without it (default: never)")
    train.add_argument("--eval-runs", type=int,
                       help=f"with --eval-every: trials per evaluation, per case (default {EVAL_RUNS})")
    _add_device_option(train)
    _add_gui_option(train)
    _add_config_options(train)
    train.set_defaults(handler=_train)
    _add_demo_commands(commands)
    _add_listing_commands(commands)
    from romannet.robot_commands import add_robot_commands  # the robot's commands, in their own module

    add_robot_commands(commands)
    return parser


def _add_listing_commands(commands) -> None:
    """``romannet info`` (the pretrained policies' model cards) and ``romannet tasks`` (every task)."""
    info = commands.add_parser(
        "info", help="the shipped pretrained policies, or the model card of one",
        description="Without NAME: the names of the pretrained policies shipped with the package. With "
        "pretrained:NAME: its model card (what it was trained on, with which command and budget, its recorded "
        "metrics, its licence).")
    info.add_argument("name", nargs="?", metavar="pretrained:NAME",
                      help="a shipped policy (default: list them all)")
    info.set_defaults(handler=_info)
    tasks = commands.add_parser(
        "tasks", help="every task with its primitives and defaults",
        description="List every task --task accepts: its primitives, its options' defaults and its default preset.")
    tasks.set_defaults(handler=_tasks)


def _info(args: argparse.Namespace) -> None:
    from romannet.evaluation.pretrained import PRETRAINED, available, format_card, read_card

    if args.name is None:
        names = available()
        print("\n".join(f"{PRETRAINED}{name}" for name in names) if names else "no pretrained policy is shipped")
        return
    if not args.name.startswith(PRETRAINED):
        raise RomannetError(f"info: give {PRETRAINED}NAME (one of: {', '.join(available())}), got {args.name!r}")
    print(format_card(read_card(args.name)))


def _tasks(args: argparse.Namespace) -> None:
    import inspect

    from romannet.config import default_preset
    from romannet.tasks import TASKS

    width = max(map(len, TASKS))
    for name, task in TASKS.items():
        defaults = [f"{p.name}={'built-in' if p.default is None else p.default}"
                    for p in inspect.signature(task).parameters.values() if p.default is not p.empty]
        print(f"{name:{width}}  {', '.join(task.primitives):17}  preset {default_preset(name):10}  "
              f"{' '.join(defaults) or '-'}")


def _add_folder_options(parser: argparse.ArgumentParser, resume: str, what: str) -> None:
    """``--resume`` (continue what --out holds) and ``--overwrite`` (replace it), one or the other."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--resume", action="store_true", help=f"{resume} (default: off)")
    group.add_argument("--overwrite", action="store_true",
                       help=f"start afresh in an --out that holds {what}: its files are removed first (default: off)")


def _train(args: argparse.Namespace) -> None:
    from romannet.learning.trainer import Trainer
    from romannet.progress import Status

    config = _training_config(args)
    device = _device(args)
    learning = config.learning
    distributed = learning.actors > 1 or args.ray_address is not None
    if distributed:
        from romannet.distributed import check_ray

        check_ray(learning.actors, args.ray_address, "--actors")
    if args.eval_runs is not None and args.eval_every is None:
        raise RomannetError("--eval-runs needs --eval-every N")
    out = args.out or Path("runs") / f"{config.task.name}-{learning.method}-seed{learning.seed}"
    with _run_folder(out, args):
        env = _make_env(config, args.gui, training=True)
        if distributed:
            from romannet.evaluation.factory import make_env
            from romannet.learning.actors import ActorLearner

            trainer = ActorLearner(env, partial(make_env, config.task, config.sim, config.env, training=True),
                                   config.model, learning, out, args.ray_address, args.device,
                                   on_actors=partial(_record_workers, config, out / "config.json"))
        else:
            trainer = Trainer(env, config.model, learning, out, device)
        if args.resume:
            with Status("resuming from the last checkpoint (replaying its trial)"):
                trainer.resume()  # refuses a checkpoint of another model before anything is written
        _start_run(config, out, args, device)
        evaluation = None
        if args.eval_every is not None:
            from romannet.evaluation.harness import PeriodicEvaluation

            evaluator = PeriodicEvaluation(config, args.eval_runs or EVAL_RUNS, device)
            evaluation = (args.eval_every, lambda: evaluator(trainer.model.state_dict()))
        _run_training(trainer, learning.iterations, out, evaluation, _hparams(config))
        if evaluation is not None:
            evaluator.close()
        env.close()


def _hparams(config: RunConfig) -> dict[str, bool | int | float | str]:
    """The scalar settings of the learning and model sections, as dotted keys (learning.tpg.sigma_y_m, ...)."""
    from romannet.typed_config import as_dict

    def flat(prefix: str, section: dict[str, Any]) -> Iterator[tuple[str, Any]]:
        for key, value in section.items():
            if isinstance(value, dict):
                yield from flat(f"{prefix}{key}.", value)
            elif isinstance(value, bool | int | float | str):
                yield f"{prefix}{key}", value

    return dict(flat("", {"learning": as_dict(config.learning), "model": as_dict(config.model)}))


def _training_config(args: argparse.Namespace) -> RunConfig:
    """A training run's configuration: with --resume the one saved in --out with the command's own flags, then
    --set; else the preset with the task flags, --set, then the command's own flags."""
    from romannet.learning.checkpoint import has_checkpoint

    flags = _flag_values(args, FLAG_KEYS[args.command])
    if args.resume:
        if args.out is None or not has_checkpoint(args.out):
            from romannet.files import present
            from romannet.learning.runs import RUN_FILES

            stopped = args.out is not None and present(args.out, RUN_FILES)
            hint = " (it stopped before its first one: start afresh with --overwrite)" if stopped else ""
            raise RomannetError(f"--resume: no checkpoint in {args.out} to resume from{hint}")
        from romannet.config import load_config

        return load_config(str(args.out / "config.json"), [*flags, *args.overrides])
    return _resolve_config(args, then=flags)


@contextmanager
def _run_folder(out: Path, args: argparse.Namespace) -> Iterator[None]:
    """A training run's folder, locked for this command and checked before any work: not of another kind, its
    ``checkpoints`` a writable folder, and a fresh run refused where an earlier one stands (unless --overwrite)."""
    from romannet.files import check_folder_entry, locked_folder, present
    from romannet.learning.checkpoint import CHECKPOINTS, has_checkpoint
    from romannet.learning.runs import RUN_FILES

    with locked_folder(out, args.command_line):
        _check_kind(out, "a training run")
        check_folder_entry(out / CHECKPOINTS)
        earlier = present(out, RUN_FILES)
        if earlier and not (args.resume or args.overwrite):
            if has_checkpoint(out):
                raise RomannetError(f"{out} already holds a training run: pass --resume to continue it, --overwrite "
                                    "to start afresh, or another --out")
            raise RomannetError(f"{out} holds a training run that stopped before its first checkpoint "
                                f"({', '.join(earlier)}): pass --overwrite to start afresh, or another --out")
        yield


def _start_run(config: RunConfig, out: Path, args: argparse.Namespace, device: torch.device) -> None:
    """Once everything is checked: the earlier run's files removed (--overwrite) and the run's config.json saved
    (with --resume, beside the provenance of the commands before), with the ``device`` the run uses."""
    from romannet.files import remove_entries
    from romannet.learning.runs import RUN_FILES

    if args.overwrite:
        remove_entries(out, RUN_FILES)
    _save_config(config, out / "config.json", args, history=args.resume, device=device)


def _run_training(trainer, iterations: int, out: Path, evaluation=None, hparams=None,
                  time_limit_s: float | None = None) -> None:
    from romannet.learning.runs import train_with_progress

    train_with_progress(trainer, iterations, out, evaluation, hparams, time_limit_s)
    if trainer.interrupted:
        state = "stopped (Ctrl-C); resume with --resume"
    elif trainer.timed_out:
        state = (f"stopped at the time limit ({time_limit_s / 60:g} min of training, "
                 f"{trainer.training_s / 60:.1f} spent)")
    else:
        state = "finished"
    print(f"{state} at iteration {trainer.iteration} of {iterations}; run in {out}")


def _save_config(config: RunConfig, path: Path, args: argparse.Namespace, history: bool = False,
                 device: torch.device | None = None) -> None:
    """Write ``config`` to ``path`` with this command's provenance (``history``: after that of the commands that
    wrote the file before), and, for a command that runs networks, the ``device`` (torch.device) it uses for the
    --device it was given."""
    from romannet.devices import device_record
    from romannet.provenance import provenance
    from romannet.typed_config import save_json, saved_provenance

    earlier = saved_provenance(path) if history else []
    record = None if device is None else device_record(args.device, device)
    with _writing(path):
        save_json(config, path, [*earlier, provenance(args.command_line, record)])


def _record_workers(config: RunConfig, path: Path, devices: list[str]) -> None:
    """Add the devices the command's Ray workers (or actors) use, one each, to its provenance record in ``path``."""
    from romannet.typed_config import save_json, saved_provenance

    records = saved_provenance(path)
    records[-1]["device"]["workers"] = devices
    with _writing(path):
        save_json(config, path, records)


@contextmanager
def _writing(path: Path) -> Iterator[None]:
    """A write that fails (a full disk) as one line naming the file."""
    from romannet.files import os_problem

    try:
        yield
    except OSError as exc:
        raise RomannetError(f"cannot write {path}: {os_problem(exc)}") from None


def _check_kind(out: Path, kind: str) -> None:
    """Refuse, in one line, a folder that holds another kind of output than ``kind`` (a key of FOLDER_KINDS)."""
    from romannet.files import present

    for other, markers in FOLDER_KINDS.items():
        found = present(out, markers) if other != kind else []
        if found:
            raise RomannetError(f"{out} holds {other} ({', '.join(found)}), not {kind}: use another --out")


def _add_demo_commands(commands) -> None:
    """``romannet demos`` and ``romannet train-demos``: learning from the oracle's demonstrations."""
    demos = commands.add_parser(
        "demos",
        help="record the oracle's demonstrations of a task",
        description="Run the task's oracle and keep the episodes whose total reward exceeds 0.99, one safetensors "
        "file each plus index.json and config.json (see romannet/learning/demos.py). Running again continues where "
        "it stopped. A folder is used by one command at a time (a second one is refused, naming the first).",
    )
    _add_task_options(demos)
    demos.add_argument("--episodes", type=int, required=True, help="how many kept episodes the folder should hold")
    demos.add_argument("--split", choices=["train", "test"], default="train",
                       help="train: seeds 0, 2, 4, ...; test: seeds 1, 3, 5, ... (default train)")
    demos.add_argument("--out", type=Path, help="the demonstrations folder (default demos/TASK-SPLIT)")
    _add_worker_options(demos, "episodes")
    _add_config_options(demos)
    demos.set_defaults(handler=_demos)

    train_demos = commands.add_parser(
        "train-demos",
        help="train PAC-RoManNet's pick and place networks from demonstrations",
        description="Learn from the first --demos episodes of --data; writes config.json, log.jsonl, TensorBoard "
        "scalars and checkpoints to --out. Ctrl-C saves a checkpoint and stops; --resume continues exactly. "
        + OUT_RULE,
    )
    _add_task_options(train_demos)
    train_demos.add_argument("--demos", type=int, help="how many demonstrations to learn from (default 100)")
    train_demos.add_argument("--data", type=Path, help="the demonstrations folder (default demos/TASK-train)")
    train_demos.add_argument("--iterations", type=int, help="total training iterations (default 1000)")
    train_demos.add_argument("--seed", type=int, help="random seed (default 0)")
    train_demos.add_argument("--learner", dest="imitation_learner", choices=["pac-romannet", "transporter"],
                             help="the networks that learn: pac-romannet (PickNet and PlaceNet, or PushNet) or "
                             "transporter (the Transporter Networks baseline: an attention FCN picks, a transport "
                             "places; its settings transporter.*) (default pac-romannet)")
    train_demos.add_argument("--out", type=Path, help="run folder (default runs/TASK-demosN-seedS)")
    train_demos.add_argument("--minutes", type=float, metavar="M",
                             help="a time limit: stop after the iteration at which the run's training time, summed "
                             "over the parts it was resumed in, passes M minutes, with a checkpoint there that "
                             "records the stop (a --resume may raise or drop the limit; default: none)")
    _add_folder_options(train_demos, "continue the run in --out from its checkpoint", "a run")
    _add_device_option(train_demos)
    _add_config_options(train_demos)
    train_demos.set_defaults(handler=_train_demos, learner="demonstrations")


def _demos(args: argparse.Namespace) -> None:
    from romannet.config import RunConfig
    from romannet.envs.policies import make_scripted_policy
    from romannet.evaluation.factory import make_env
    from romannet.files import locked_folder
    from romannet.learning.demos import DemoFolder, record_demos, record_demos_parallel
    from romannet.progress import ProgressBar
    from romannet.tasks import TASKS
    from romannet.typed_config import as_dict

    parallel = _parallel(args)
    config = _resolve_config(args)
    out = args.out or Path("demos") / f"{config.task.name}-{args.split}"
    with locked_folder(out, args.command_line):
        _check_kind(out, "demonstrations")
        env = _make_env(config)
        demos = DemoFolder.create_or_continue(out, config.task.name, args.split, as_dict(config), env,
                                              as_dict(RunConfig()), TASKS[config.task.name].revision)
        _save_config(config, out / "config.json", args, history=True)
        already = len(demos)
        with ProgressBar(f"{config.task.name} demos", args.episodes, already, unit="episodes", per="min") as bar:
            def on_episode(_episode: object, kept: bool) -> None:
                if kept:
                    bar.update()

            if parallel:
                record_demos_parallel(partial(make_env, config.task, config.sim, config.env),
                                      partial(make_scripted_policy, "oracle"), demos, args.episodes, args.workers,
                                      args.ray_address, on_episode)
            else:
                record_demos(env, make_scripted_policy("oracle", env), demos, args.episodes, on_episode)
        env.close()
    print(f"{len(demos)} episodes kept ({len(demos) - already} new), {len(demos.index['rejected'])} seeds rejected "
          f"in all; written to {out}")


def _train_demos(args: argparse.Namespace) -> None:
    from romannet.config import RunConfig
    from romannet.learning.demos import DemoFolder
    from romannet.learning.imitation import task_kind
    from romannet.learning.transporter import demo_trainer
    from romannet.tasks import TASKS
    from romannet.typed_config import as_dict

    if args.minutes is not None and not args.minutes > 0:
        raise RomannetError(f"--minutes must be > 0, got {args.minutes:g}")
    config = _training_config(args)
    device = _device(args)
    data = Path(config.imitation.data or Path("demos") / f"{config.task.name}-train")
    # the run names the data it learned from
    config = replace(config, imitation=replace(config.imitation, data=str(data)))
    imitation = config.imitation
    demos = DemoFolder.open(data)
    demos.check_revision(TASKS[config.task.name].revision)
    demos.check_config(as_dict(config), as_dict(RunConfig()))
    kind = task_kind(TASKS[config.task.name].primitives)
    out = args.out or Path("runs") / f"{config.task.name}-demos{imitation.demos}-seed{imitation.seed}"
    with _run_folder(out, args):
        trainer = demo_trainer(demos, config.model, config.transporter, imitation, out, kind, device)
        if args.resume:
            trainer.resume()  # refuses a checkpoint of another model before anything is written
        _start_run(config, out, args, device)
        _run_training(trainer, imitation.iterations, out,
                      time_limit_s=None if args.minutes is None else 60 * args.minutes)


def _show(args: argparse.Namespace) -> None:
    from romannet.evaluation.episodes import record_episode, write_video
    from romannet.files import check_writable_folder

    if args.out.suffix.lower() not in (".gif", ".mp4"):
        raise RomannetError(f"{args.out}: the episode must be written as .gif or .mp4")
    if not args.fps > 0:
        raise RomannetError(f"--fps must be > 0, got {args.fps}")
    if args.out.is_dir():
        raise RomannetError(f"{args.out} is a folder: give the episode's file, e.g. {args.out / 'episode.gif'}")
    check_writable_folder(args.out.parent)  # before the episode is played, not after
    config = _resolve_config(args, _policy_base(args.policy))
    device = _device(args)
    from romannet.evaluation.factory import make_policy

    env = _make_env(config, args.gui)
    policy = make_policy(args.policy, env, config, device)
    case = args.case
    if args.task == "challenging-arrangements" and case is None:
        case = env.task.cases[0].name
    frames = record_episode(env, policy, args.seed, case)
    env.close()
    write_video(frames, args.out, args.fps)
    print(f"{len(frames) - 2} actions, written to {args.out}")


def _add_worker_options(parser: argparse.ArgumentParser, work: str) -> None:
    """``--workers`` and ``--ray-address``: ``work`` ("trials", "episodes") in parallel Ray workers."""
    parser.add_argument("--workers", type=int, default=1,
                        help=f"{work} in parallel Ray workers, each with its own simulator (default 1: no Ray)")
    parser.add_argument("--ray-address",
                        help="join this Ray cluster (host:port) instead of starting a local one (default: a local one)")


def _parallel(args: argparse.Namespace) -> bool:
    """Whether ``--workers``/``--ray-address`` ask for Ray; refuses, in one line, a missing Ray or an unreachable
    address before any work."""
    if args.workers == 1 and args.ray_address is None:
        return False
    from romannet.distributed import check_ray

    check_ray(args.workers, args.ray_address)
    return True


def _check_minima(args: argparse.Namespace) -> None:
    """Refuse, in one line, a count flag below its least value (FLAG_MINIMA), before any work."""
    for dest, least in FLAG_MINIMA.items():
        value = getattr(args, dest, None)
        if value is not None and value < least:
            raise RomannetError(f"--{dest.replace('_', '-')} must be >= {least}, got {value}")


def _add_task_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", required=True, help=f"the task (romannet tasks lists them): {', '.join(TASK_NAMES)}")
    parser.add_argument("--objects", type=int, help="clutter removal: blocks dropped (default 10)")
    parser.add_argument("--goal-height", type=int, help="block stacking: goal stack height, 2 to 5 (default 4)")
    parser.add_argument("--cases", type=Path, help="challenging arrangements: an arrangement file (default: the 11)")


def _flag_values(args: argparse.Namespace, flags: dict[str, str]) -> list[tuple[str, Any]]:
    """(config key, value) of each flag of ``flags`` (dest -> key, a row of FLAG_KEYS) that was given."""
    values = ((key, getattr(args, dest)) for dest, key in flags.items())
    return [(key, str(value) if isinstance(value, Path) else value) for key, value in values if value is not None]


def _task_values(args: argparse.Namespace) -> list[tuple[str, Any]]:
    """The task flags' configuration values; a flag that does not apply to the task is refused."""
    for dest, task in TASK_FLAG_TASKS.items():
        if getattr(args, dest) is not None and task != args.task:
            raise RomannetError(f"--{dest.replace('_', '-')} does not apply to task '{args.task}'")
    return _flag_values(args, FLAG_KEYS["task"])


def _resolve_config(args: argparse.Namespace, base: str | None = None,
                    then: Sequence[tuple[str, Any]] = ()) -> RunConfig:
    """The preset (or a run's saved config) with the task flags, --set, then the values ``then``."""
    from romannet.config import default_preset, load_config

    return load_config(base or args.preset or default_preset(args.task), [*_task_values(args), *args.overrides, *then])


def _make_env(config: RunConfig, gui: bool = False, training: bool = False):
    """The command's environment (``training``: a training run's, see ``make_env``); ``gui`` (--gui) opens
    PyBullet's viewer on it alone, leaving the saved configuration (and so every later command from it) headless."""
    from romannet.evaluation.factory import make_env

    return make_env(config.task, _with_gui(config.sim, gui), config.env, training)


def _with_gui(sim, gui: bool):
    return replace(sim, physics=replace(sim.physics, gui=True)) if gui else sim


def _policy_base(policy: str) -> str | None:
    from romannet.evaluation.factory import policy_config_path

    return policy_config_path(policy)


def _evaluate(args: argparse.Namespace) -> None:
    from romannet.evaluation.factory import check_checkpoint, make_policy, policy_label
    from romannet.evaluation.harness import evaluate, trial_plan
    from romannet.evaluation.metrics import format_table, summarise
    from romannet.evaluation.records import EVALUATION_FILES, TRIALS_NAME, evaluation_cases, finished_trials
    from romannet.files import locked_folder, present, remove_entries, write_text_atomically
    from romannet.progress import ProgressBar

    check_checkpoint(args.policy, args.checkpoint)
    parallel = _parallel(args)
    config = _resolve_config(args, _policy_base(args.policy))
    device = _device(args)
    env = _make_env(config, args.gui)
    policy = make_policy(args.policy, env, config, device, args.checkpoint)
    policy_name = policy_label(args.policy, args.checkpoint)
    cases = evaluation_cases(args.task, env.task, args.case)
    out = args.out or Path("out") / "evaluate" / f"{args.task}-{policy_name}"
    with locked_folder(out, args.command_line):
        _check_kind(out, "an evaluation")
        trials_path = out / TRIALS_NAME
        plan = trial_plan(cases, args.runs, args.seed, args.seed_step)
        if args.resume:
            kept = finished_trials(out, config, policy_name, {seed for _, _, seed in plan}, args.split)
        else:
            earlier = present(out, EVALUATION_FILES[1:])  # a config.json alone holds no result
            # the default folder (no --out) holds the latest evaluation of its task and policy, replaced as it stands
            if earlier and args.out is not None and not args.overwrite:
                raise RomannetError(f"{out} already holds an evaluation ({', '.join(earlier)}): pass --resume to "
                                    "continue it, --overwrite to replace it, or another --out")
            remove_entries(out, EVALUATION_FILES)
            kept = {}
        _save_config(config, out / "config.json", args, history=args.resume, device=device)
        todo = [entry for entry in plan if entry[2] not in kept]
        with ProgressBar(f"{args.task} / {policy_name}", len(plan), len(kept), unit="trials", per="min",
                         quiet=args.json) as bar:
            if parallel:
                from romannet.evaluation.parallel import evaluate_parallel

                new = evaluate_parallel(config, args.policy, todo, args.workers, args.ray_address, trials_path,
                                        on_trial=lambda _: bar.update(), split=args.split, device=args.device,
                                        on_workers=partial(_record_workers, config, out / "config.json"),
                                        checkpoint=args.checkpoint)
            else:
                new = evaluate(env, policy, policy_name, todo, trials_path, on_trial=lambda _: bar.update(),
                               split=args.split)
        env.close()
        by_seed = {**kept, **{record.seed: record for record in new}}
        records = [by_seed[seed] for _, _, seed in plan]
        summary = summarise(records, env.task.name, policy_name, partial_credit=env.task.partial_credit)
        if Path(args.policy).is_dir():  # which weights of the run: the iteration of the checkpoint evaluated
            summary = {"checkpoint": policy.iteration, **summary}
        with _writing(out / "metrics.json"):
            write_text_atomically(out / "metrics.json", json.dumps(summary, indent=2) + "\n")
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_table(summary))
        print(f"written to {out}")


def _render(args: argparse.Namespace) -> None:
    from romannet.config import load_config
    from romannet.files import check_writable_folder
    from romannet.progress import Status
    from romannet.sim.render import render_scene
    from romannet.sim.workbench import check_clutter

    config = load_config(args.preset or "cpu", args.overrides)
    if args.case is not None and args.cases is None:
        raise RomannetError("--case needs --cases FILE")
    if args.cases is None:
        if args.objects < 0:
            raise RomannetError(f"--objects must be >= 0, got {args.objects}")
        check_clutter(args.objects, config.sim.workspace, "--objects")
    _check_kind(args.out, "a rendered scene")
    check_writable_folder(args.out)
    what = f"dropping {args.objects} blocks" if args.cases is None else f"placing the case of {args.cases}"
    with Status(f"{what} and rendering the scene"):
        scene, shape = render_scene(_with_gui(config.sim, args.gui), args.out, args.seed, args.objects, args.cases,
                                    args.case)
    _save_config(config, args.out / "config.json", args)
    print(f"rendered {len(scene['objects'])} objects, heightmap {shape[0]} x {shape[1]} "
          f"at {config.sim.heightmap.resolution} m, to {args.out}")


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    args.command_line = shlex.join(["romannet", *argv])  # as the lock and the provenance record it
    try:
        _check_minima(args)
        args.handler(args)
    except RomannetError as exc:
        print(f"romannet: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("romannet: interrupted", file=sys.stderr)
        return 130
    return 0
