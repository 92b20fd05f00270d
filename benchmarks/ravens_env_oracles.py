"""Score the scripted oracle of every Ravens task (romannet.ravens) with Ravens' metrics, and record it.

    python benchmarks/ravens_env_oracles.py [--runs 20] [--small] [--only TASK ...]

Episode k uses test seed 2k + 1 (test mode). ``--small`` uses the CPU sizes (three 320 x 240 views, a 160 x 80 map
at 6.25 mm); the default is Ravens' (three 640 x 480 views, 320 x 160 at 3.125 mm). Results go to
benchmarks/results/ravens-env-oracles.json (merged with the tasks already recorded there).
"""

from __future__ import annotations

import argparse
import json
import time

from record import RESULTS, write
from romannet.ravens.config import RavensConfig
from romannet.ravens.env import RavensEnv
from romannet.ravens.evaluate import evaluate
from romannet.ravens.policies import OraclePolicy
from romannet.ravens.tasks import available

NAME = "ravens-env-oracles"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--small", action="store_true", help="the CPU sizes instead of Ravens'")
    parser.add_argument("--only", nargs="*", default=None, help="these tasks only")
    args = parser.parse_args()
    config = (RavensConfig(camera_width=320, camera_height=240, camera_fx=225.0, camera_fy=225.0, resolution=0.00625)
              if args.small else RavensConfig())
    path = RESULTS / f"{NAME}.json"
    results = json.loads(path.read_text())["results"] if path.exists() else {}
    for task in args.only or available():
        env = RavensEnv(task, config)
        started = time.perf_counter()
        summary = evaluate(env, OraclePolicy(env), "oracle", args.runs)
        env.close()
        summary.update(wall_time_s=round(time.perf_counter() - started, 1),
                       sizes="small" if args.small else "ravens", resolution=config.resolution,
                       camera=[config.camera_width, config.camera_height], rotations=config.rotations)
        results[task] = summary
        print(task, json.dumps(summary), flush=True)
        write(NAME, results)


if __name__ == "__main__":
    main()
