#!/usr/bin/python3
"""Runs variants of one spec over several seeds and tables the front statistics with error bars
from the spread between seeds (docs/NUMERICS.md's multi-seed tables).

  bench/seeds.py --base '{"scene": "strip2d", "params": {"width": 60, "beta": 0.5}, "stop": {"time": 3}}' \
      --variant 'blend 0.01={"params": {"parallel_blend_sine": 0.01}}' --variant 'blend 0.1={}' \
      --seeds 1-6 --from 1.5 --work data/seeds-blend

Each run is `colony run --threads 1`, `--jobs` at a time; a run whose file already holds the same
spec is not redone. Per run: the front speed (least-squares slope of front_position over
[--from, T]), the mean roughness over the same window and the biomass rate (slope of biomass).
Printed: mean +- standard error over seeds, and the mean wall time per run.
Needs Debian's python3-h5py and python3-numpy.
"""
import argparse
import concurrent.futures as cf
import json
import os
import subprocess
import sys

import h5py
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def merge(a, b):
    out = dict(a)
    for k, v in b.items():
        out[k] = merge(out.get(k, {}), v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def seeds_of(text):
    if "-" in text:
        lo, hi = text.split("-")
        return list(range(int(lo), int(hi) + 1))
    return [int(s) for s in text.split(",")]


def run(colony, spec, path):
    if os.path.exists(path):
        try:
            with h5py.File(path, "r") as f:
                status = f.attrs["status"]
                status = status.decode() if isinstance(status, bytes) else status
                if json.loads(f["/parameters/spec"][()].decode()) == spec and status != "running":
                    return path
        except Exception:
            pass
    spec_path = path[:-3] + ".json"
    with open(spec_path, "w") as f:
        json.dump(spec, f)
    subprocess.run([colony, "run", spec_path, "-o", path, "--threads", "1", "--quiet"], check=False,
                   stdout=subprocess.DEVNULL)
    return path


def summarise(path, t_from):
    with h5py.File(path, "r") as f:
        obs = f["/observables"]
        out = {"status": f.attrs["status"]}
        for name in ("front_position", "roughness", "biomass"):
            t = obs[name]["time"][()]
            y = obs[name]["value"][()]
            sel = t >= t_from - 1e-12
            out[name] = (t[sel], y[sel])
        out["wall"] = float(f["/timing/wall_seconds"][()]) if "/timing/wall_seconds" in f else float("nan")
        if isinstance(out["status"], bytes):
            out["status"] = out["status"].decode()
    t, x = out["front_position"]
    speed = np.polyfit(t, x, 1)[0]
    rough = float(np.mean(out["roughness"][1]))
    tb, b = out["biomass"]
    rate = np.polyfit(tb, b, 1)[0]
    return speed, rough, rate, out["wall"], out["status"]


def stats(v):
    v = np.asarray(v, dtype=float)
    return v.mean(), (v.std(ddof=1) / np.sqrt(len(v)) if len(v) > 1 else 0.0)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", required=True, help="the spec every variant patches (JSON)")
    ap.add_argument("--variant", action="append", default=[], help="NAME=JSON patch; repeat")
    ap.add_argument("--seeds", default="1-4")
    ap.add_argument("--from", dest="t_from", type=float, required=True, help="start of the fit window, h")
    ap.add_argument("--work", required=True)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--colony", default=os.path.join(ROOT, "build/bin/colony"))
    a = ap.parse_args()
    base = json.loads(a.base)
    variants = []
    for v in a.variant or ["base={}"]:
        name, _, patch = v.partition("=")
        variants.append((name, json.loads(patch or "{}")))
    os.makedirs(a.work, exist_ok=True)
    jobs = []
    for name, patch in variants:
        for seed in seeds_of(a.seeds):
            spec = merge(merge(base, patch), {"seed": seed})
            safe = "".join(c if c.isalnum() or c in "._-" else "_" for c in name)
            jobs.append((name, seed, spec, os.path.join(a.work, f"{safe}_seed{seed}.h5")))
    with cf.ThreadPoolExecutor(a.jobs) as pool:
        paths = list(pool.map(lambda j: run(a.colony, j[2], j[3]), jobs))
    print(f"| variant | runs | front speed (um/h) | roughness (um^2) | biomass rate (um^2/h) | wall per run (s) |")
    print("|---|---|---|---|---|---|")
    for name, _ in variants:
        rows = [summarise(p, a.t_from) for (n, _, _, _), p in zip(jobs, paths) if n == name]
        bad = [r[4] for r in rows if r[4] != "successful"]
        if bad:
            print(f"{name}: {len(bad)} run(s) did not succeed: {bad}", file=sys.stderr)
        s, r, b = stats([x[0] for x in rows]), stats([x[1] for x in rows]), stats([x[2] for x in rows])
        w = np.mean([x[3] for x in rows])
        print(f"| {name} | {len(rows)} | {s[0]:.2f} +- {s[1]:.2f} | {r[0]:.3f} +- {r[1]:.3f} | {b[0]:,.0f} +- {b[1]:,.0f} | {w:.1f} |")


if __name__ == "__main__":
    main()
