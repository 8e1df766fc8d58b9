"""The MuJoCo studies of ``cargo xtask physics`` (``docs/physics.md``):
``python -m wmr.physics_study --out DIR [--seeds N] [--jobs J]``.

Every study runs the default (repaired) controller with the AUKF, the UKF
and the slip-blind UKF (the library's slip model), the AUKF with the
scenario's own slip model (the paper's random walk, unguarded), and the
AUKF with the printed law and with Kanayama's, on seeds ``0..N``. ``DIR/runs.csv`` has one row per run (the
numbers of ``wmr.physics.summary``); ``DIR/trace_<study>.csv`` has seed 0's
three filters under the default controller, step by step.
"""

import argparse
import csv
import multiprocessing
import os
import sys
import time

from . import physics

#: (study, scenario): the paper's four and the slip-rich one.
STUDIES = (
    ("paper-line", "paper-line"),
    ("paper-circle", "paper-circle"),
    ("exp-line", "exp-line"),
    ("exp-circle", "exp-circle"),
    ("slip-rich", os.path.join("xtask", "physics", "slip-rich.toml")),
)

#: (arm, filter, slip_blind, law, slip model, the drive the controller knows).
ARMS = (
    ("aukf", "aukf", False, "repaired", "library", None),
    ("ukf", "ukf", False, "repaired", "library", None),
    ("slip-blind ukf", "ukf", True, "repaired", "library", None),
    ("aukf, paper's slip model", "aukf", False, "repaired", "scenario", None),
    ("aukf, printed law", "aukf", False, "printed", "library", None),
    ("aukf, kanayama", "aukf", False, "kanayama", "library", None),
    ("aukf, drive known: motors", "aukf", False, "repaired", "library", "motors"),
    ("aukf, drive known: motors on ice", "aukf", False, "repaired", "library", "ice"),
)

_DRIVES = {None: None, "motors": physics.MOTORS, "ice": physics.MOTORS_ON_ICE}

TRACE = ("t", "x", "y", "ref_x", "ref_y", "e", "pose_err", "i_l", "i_r", "delta",
         "est_i_l", "est_i_r", "est_delta", "sd_i_l", "sd_i_r", "sd_delta",
         "cmd_omega_l", "cmd_omega_r", "torque_l", "torque_r")

_BEDS = {}


def _bed(scenario):
    if scenario not in _BEDS:
        _BEDS[scenario] = physics.Testbed(scenario)
    return _BEDS[scenario]


def _one(job):
    study, scenario, arm, filt, blind, law, model, drive, seed = job
    start = time.perf_counter()
    run = _bed(scenario).run(filt, seed=seed, law=law, slip_blind=blind, slip_model=model,
                             drive=_DRIVES[drive])
    s = physics.summary(run)
    s["wall"] = time.perf_counter() - start
    trace = run if (seed == 0 and law == "repaired" and drive is None) else None
    return (study, arm, seed), s, trace


def _fmt(v):
    if isinstance(v, bool):
        return "1" if v else "0"
    return repr(float(v))


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m wmr.physics_study")
    ap.add_argument("--out", required=True)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--study", action="append", help="only these studies")
    a = ap.parse_args(argv)
    studies = [s for s in STUDIES if not a.study or s[0] in a.study]
    jobs = [(st, sc, arm, f, b, law, model, drive, seed) for st, sc in studies
            for arm, f, b, law, model, drive in ARMS for seed in range(a.seeds)]
    os.makedirs(a.out, exist_ok=True)
    start = time.perf_counter()
    with multiprocessing.Pool(max(1, a.jobs)) as pool:
        results = pool.map(_one, jobs, chunksize=1)
    keys = None
    rows, traces = [], {}
    for (study, arm, seed), s, trace in results:
        keys = keys or sorted(k for k in s if k != "wall")
        rows.append([study, arm, str(seed)] + [_fmt(s[k]) for k in keys] + [f"{s['wall']:.4f}"])
        if trace is not None:
            traces.setdefault(study, []).append((arm, trace))
    _write(os.path.join(a.out, "runs.csv"), ["study", "arm", "seed"] + keys + ["wall_s"], rows)
    for study, arms in traces.items():
        head = ["arm"] + list(TRACE)
        out = []
        for arm, run in arms:
            for k in range(len(run["t"])):
                out.append([arm] + [_fmt(run[c][k]) for c in TRACE])
        _write(os.path.join(a.out, f"trace_{study}.csv"), head, out)
    print(f"{len(jobs)} MuJoCo runs in {time.perf_counter() - start:.1f} s", file=sys.stderr)


def _write(path, head, rows):
    tmp = path + ".tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(head)
        w.writerows(rows)
    os.replace(tmp, path)


if __name__ == "__main__":
    main()
