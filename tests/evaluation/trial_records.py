"""Trial records for the tests of the records and of the metrics."""

from romannet.evaluation.records import ActionRecord, TrialRecord
from romannet.sim.actions import PixelAction


def act(primitive: str = "pick", success: bool = True, progress: float = 0.5, **extra) -> ActionRecord:
    fields = {"rotation": 3, "row": 10, "col": 20, "x": 0.01, "y": -0.02, "theta": 0.5} | extra
    action = PixelAction(primitive, *(fields.pop(name) for name in ("rotation", "row", "col")))
    return ActionRecord(action, success=success, progress=progress, **fields)


def trial(
    actions: list[ActionRecord],
    done: bool = True,
    ideal: int = 2,
    case: str = "clutter-10",
    run: int = 0,
    cutoff: bool = False,
    step_cap: bool = False,
    task: str = "clutter",
    policy: str = "pac",
) -> TrialRecord:
    return TrialRecord(
        task=task,
        case=case,
        run=run,
        seed=1000 + run,
        policy=policy,
        ideal_actions=ideal,
        done=done,
        cutoff=cutoff,
        step_cap=step_cap,
        actions=actions,
        wall_time_s=1.5,
    )


def picks(successes: int, failures: int) -> list[ActionRecord]:
    return [act("pick", True)] * successes + [act("pick", False)] * failures
