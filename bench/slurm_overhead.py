#!/usr/bin/python3
"""What a Slurm-submitted run costs against a local one, side by side in one session.

The same spec (strip2d W = 60 um to 2 h, one thread) is run, in alternation, REPEATS times each:
  A  `colony run` on its own, under /usr/bin/time (wall, peak RSS);
  L  a job of colonyd --executor local (its worker pool);
  S  a job of colonyd --executor slurm on a one-node Slurm cluster started here
     (tests/slurm/cluster.py), its colony run wrapped in /usr/bin/time for the peak RSS.
For L and S: the latency a client sees (POST to a final status on GET /jobs/ID, polled every
20 ms) and the run's own wall time (/timing/wall_seconds); the overhead is their difference.
Prints a Markdown table for docs/BENCHMARKS.md. Needs root (the cluster's daemons).
Usage: bench/slurm_overhead.py COLONYD COLONY [REPEATS]
"""
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "..", "tests", "slurm"))
from cluster import Cluster  # noqa: E402

colonyd, colony = (os.path.abspath(a) for a in sys.argv[1:3])
repeats = int(sys.argv[3]) if len(sys.argv) > 3 else 3
work = tempfile.mkdtemp(prefix="colony-slurm-bench-")
spec = {"scene": "strip2d", "seed": 5, "params": {"width": 60}, "stop": {"time": 2.0},
        "output": {"metrics_interval": 0.01, "snapshot_interval": 0.1}}
spec_file = os.path.join(work, "spec.json")
json.dump(spec, open(spec_file, "w"))


def http(method, url, body=None):
    req = urllib.request.Request(url, method=method, data=None if body is None else json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"} if body is not None else {})
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.loads(r.read())


def start_daemon(name, args, env=None):
    port_file = os.path.join(work, name + ".port")
    p = subprocess.Popen([colonyd, "--port", "0", "--port-file", port_file, "--data-dir", os.path.join(work, name)] + args,
                         stderr=open(os.path.join(work, name + ".log"), "w"), env=env)
    while not os.path.exists(port_file):
        time.sleep(0.02)
    return p, "http://127.0.0.1:" + open(port_file).read().strip()


def h5_scalar(path, ds):
    out = subprocess.run(["h5dump", "-d", ds, path], capture_output=True, text=True).stdout
    m = re.search(r"\(0\): ([0-9.e+-]+)", out)
    return float(m.group(1)) if m else float("nan")


def job_run(base, data):
    t0 = time.time()
    jid = http("POST", base + "/processes/strip2d/execution", spec)["jobID"]
    while True:
        s = http("GET", base + "/jobs/" + jid)
        if s["status"] in ("successful", "failed", "dismissed"):
            break
        time.sleep(0.02)
    latency = time.time() - t0
    f = os.path.join(work, data, "jobs", jid, "result.h5")
    return latency, h5_scalar(f, "/timing/wall_seconds"), jid


# The compute node's colony, wrapped for its peak RSS (the wrapper's own cost is a fork).
wrapper = os.path.join(work, "colony-timed")
open(wrapper, "w").write(f'#!/bin/sh\nexec /usr/bin/time -a -o "$PWD/peak.txt" -f %M {colony} "$@"\n')
os.chmod(wrapper, 0o755)

rows = {"A": [], "L": [], "S": []}
with Cluster(os.path.join(work, "cluster"), cpus=2) as c:
    pl, local = start_daemon("local", ["--workers", "1", "--threads-per-job", "1"])
    ps, slurm = start_daemon("slurm", ["--executor", "slurm", "--threads-per-job", "1", "--slurm-poll-seconds", "0.5",
                                      "--colony", wrapper], env=c.env)
    for k in range(repeats):
        t0 = time.time()
        out = subprocess.run(["/usr/bin/time", "-f", "%e %M", colony, "run", spec_file, "-o", os.path.join(work, f"a{k}.h5"),
                              "--threads", "1", "--quiet"], capture_output=True, text=True)
        wall, kb = out.stderr.strip().split()[-2:]
        rows["A"].append((time.time() - t0, h5_scalar(os.path.join(work, f"a{k}.h5"), "/timing/wall_seconds"), int(kb)))
        lat, run_wall, _ = job_run(local, "local")
        rows["L"].append((lat, run_wall, None))
        lat, run_wall, jid = job_run(slurm, "slurm")
        peak_file = os.path.join(work, "slurm", "jobs", jid, "peak.txt")
        peak = open(peak_file).read().split() if os.path.exists(peak_file) else []
        rows["S"].append((lat, run_wall, int(peak[-1]) if peak else None))
        print(f"round {k + 1}: A {rows['A'][-1]}, L {rows['L'][-1]}, S {rows['S'][-1]}", flush=True)
    for p in (pl, ps):
        p.terminate()
        p.wait()

med = {k: (statistics.median(r[0] for r in v), statistics.median(r[1] for r in v)) for k, v in rows.items()}
print()
print("| how | latency, POST to final status (median) | the run's own wall time | overhead (latency - run) | peak RSS of the run |")
print("|---|---|---|---|---|")
names = {"A": "`colony run` alone (process start to exit)", "L": "colonyd, local worker pool", "S": "colonyd, Slurm (sbatch, squeue every 0.5 s)"}
for k in ("A", "L", "S"):
    lat, run = med[k]
    peaks = [r[2] for r in rows[k] if r[2]]
    print(f"| {names[k]} | {lat:.2f} s ({', '.join(f'{r[0]:.2f}' for r in rows[k])}) | {run:.2f} s | {lat - run:+.2f} s |"
          f" {str(max(peaks) // 1024) + ' MiB' if peaks else '-'} |")
print(f"\nSlurm against local: latency {med['S'][0] / med['L'][0]:.3f}x, run wall {med['S'][1] / med['L'][1]:.3f}x")
shutil.rmtree(work, ignore_errors=True)
