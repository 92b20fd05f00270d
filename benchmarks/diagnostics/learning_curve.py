"""Learning curves of a training run from its log.jsonl: success rate of each primitive and trials completed,
per window of iterations, as a PNG and a JSON file.

    python -m benchmarks.diagnostics.learning_curve RUN_DIR [--window 100] [--name NAME]

Writes benchmarks/results/NAME.png and NAME.json (NAME defaults to the run folder's name).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from benchmarks.common import RESULTS, read_log, write


def curves(rows: list[dict], window: int) -> list[dict]:
    """Per window: iterations, each primitive's attempts and successes, trials ended and completed."""
    out = []
    for start in range(0, len(rows), window):
        chunk = rows[start : start + window]
        entry = {"start": start, "end": start + len(chunk), "trials_ended": sum(r["trial_end"] for r in chunk),
                 "trials_completed": sum(r["done"] for r in chunk)}
        for primitive in ("push", "pick", "place"):
            tries = [r for r in chunk if r["primitive"] == primitive]
            entry[f"{primitive}_attempts"] = len(tries)
            entry[f"{primitive}_success_rate"] = sum(r["X"] for r in tries) / len(tries) if tries else None
        out.append(entry)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--window", type=int, default=100)
    parser.add_argument("--name")
    args = parser.parse_args()
    rows = read_log(args.run_dir)
    name = args.name or args.run_dir.name
    data = curves(rows, args.window)
    config = json.loads((args.run_dir / "config.json").read_text())
    import matplotlib  # the plots' optional extra: `curves` serves the experiments without it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(7, 4))
    centres = [(d["start"] + d["end"]) / 2 for d in data]
    for primitive in ("push", "pick", "place"):
        rates = [d[f"{primitive}_success_rate"] for d in data]
        if any(r is not None for r in rates):
            values = [float("nan") if r is None else r for r in rates]
            axis.plot(centres, values, marker="o", label=f"{primitive} success")
    completion = [d["trials_completed"] / d["trials_ended"] if d["trials_ended"] else float("nan") for d in data]
    axis.plot(centres, completion, linestyle="--", marker="s", label="trials completed / ended")
    axis.set_xlabel("training iteration")
    axis.set_ylabel(f"rate over windows of {args.window} iterations")
    axis.set_ylim(0, 1)
    axis.set_title(f"{config['task']['name']} ({config['learning']['method']}, {config['preset']} preset)")
    axis.legend()
    axis.grid(alpha=0.3)
    figure.tight_layout()
    RESULTS.mkdir(parents=True, exist_ok=True)
    figure.savefig(RESULTS / f"{name}.png", dpi=110)
    write(name, {"run_dir": str(args.run_dir), "iterations": len(rows), "window": args.window, "curve": data})
    print("written", RESULTS / f"{name}.png")


if __name__ == "__main__":
    main()
