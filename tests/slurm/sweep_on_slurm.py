#!/usr/bin/python3
"""A sweep through a real one-node Slurm cluster (tests/slurm/cluster.py: slurmctld, slurmd and
munged started here, in a temporary folder) with colonyd --executor slurm, while its runs are
disturbed:
  * one run is scancel'ed by hand (as an administrator or a preemption would) mid-run,
  * colonyd is killed -9 mid-sweep and started again (it must re-attach to its Slurm jobs),
  * the node fails: slurmd and every job process on it killed, slurmd started again later.
Every run must end successful, those interrupted resumed from a checkpoint (attempts > 1 and
/timing/attempt > 1 in the file), and every file must equal (h5diff, /timing aside) the same
sweep on the local executor and `colony run` of the run's spec. Then DELETE of a run in Slurm
must scancel it and leave it dismissed, and a sweep's summary must list every run.
Usage: sweep_on_slurm.py COLONYD COLONY WORKDIR
"""
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cluster import Cluster  # noqa: E402

if os.geteuid() != 0:
    print("skipped: the test cluster's slurmctld, slurmd and munged run as root")
    sys.exit(77)
colonyd, colony, work = (os.path.abspath(a) for a in sys.argv[1:4])
shutil.rmtree(work, ignore_errors=True)
os.makedirs(work)
failures = []
t_start = time.time()


def log(*a):
    print(f"[{time.time() - t_start:6.1f} s]", *a, flush=True)


def fail(what):
    log("FAIL", what)
    failures.append(what)


def http(method, url, body=None):
    req = urllib.request.Request(url, method=method, data=None if body is None else json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"} if body is not None else {})
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            raw = r.read()
            return r.status, json.loads(raw) if raw and r.headers.get_content_type() == "application/json" else raw
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read() or b"null")


class Daemon:
    def __init__(self, name, data, args, env=None):
        self.port_file = os.path.join(work, name + ".port")
        if os.path.exists(self.port_file):
            os.remove(self.port_file)
        self.log = open(os.path.join(work, name + ".log"), "a")
        self.p = subprocess.Popen([colonyd, "--port", "0", "--port-file", self.port_file, "--data-dir", data] + args,
                                  stderr=self.log, env=env)
        for _ in range(400):
            if os.path.exists(self.port_file):
                break
            time.sleep(0.025)
        self.base = "http://127.0.0.1:" + open(self.port_file).read().strip()

    def kill(self):
        self.p.send_signal(signal.SIGKILL)
        self.p.wait()

    def stop(self):
        self.p.send_signal(signal.SIGTERM)
        self.p.wait(timeout=60)


def runs_of(d, sweep_id):
    st, info = http("GET", f"{d.base}/jobs/{sweep_id}")
    return info, info.get("runs", [])


def job(d, jid):
    return http("GET", f"{d.base}/jobs/{jid}")[1]


def wait_final(d, sweep_id, seconds):
    until = time.time() + seconds
    while time.time() < until:
        info, runs = runs_of(d, sweep_id)
        if info["status"] in ("successful", "failed", "dismissed"):
            return info, runs
        time.sleep(0.5)
    return runs_of(d, sweep_id)


# Runs of 5-15 s each on one core, a checkpoint every 0.3 s of wall time.
sweep = {"base": {"scene": "strip2d", "params": {"width": 80, "beta": 0.5}, "stop": {"time": 1.5},
                  "output": {"metrics_interval": 0.02, "snapshot_interval": 0.25, "checkpoint_interval": 0.3,
                             "nutrient_snapshots": False}},
         "axes": [{"field": "params.E", "values": [2e6, 8e6]}], "seeds": 2}

slurm_dir = os.path.join(work, "slurm")
with Cluster(slurm_dir, cpus=2) as c:
    log(f"cluster up: node {c.hostname}, SLURM_CONF={c.conf_path}")
    slurm_args = ["--executor", "slurm", "--slurm-partition", "debug", "--slurm-poll-seconds", "0.5",
                  "--threads-per-job", "1", "--colony", colony]
    data_s = os.path.join(work, "data-slurm")
    d = Daemon("colonyd-slurm", data_s, slurm_args, env=c.env)
    st, info = http("POST", d.base + "/processes/sweep/execution", sweep)
    assert st == 201, (st, info)
    sid = info["jobID"]
    log(f"sweep {sid[:8]} accepted: {info['message']}")

    def running_with_checkpoint(exclude=()):
        _, runs = runs_of(d, sid)
        for r in runs:
            j = job(d, r["jobID"])
            if j["status"] == "running" and j.get("checkpoint") and r["jobID"] not in exclude and j.get("progress", 0) < 70:
                return j
        return None

    interrupted = set()
    # 1. scancel of one run, by hand, mid-run.
    until = time.time() + 120
    j = None
    while time.time() < until and not (j := running_with_checkpoint()):
        time.sleep(0.2)
    if not j:
        fail("no run was ever running with a checkpoint")
    else:
        slurm_id = j["executor"].split(":")[1]
        log(f"scancel {slurm_id} (run {j['sweep']['index']}, {j['progress']}%, checkpoint at step {j['checkpoint']['step']})")
        subprocess.run(["scancel", slurm_id], env=c.env, check=True)
        interrupted.add(j["jobID"])

    # 2. colonyd killed and started again: it must follow its Slurm jobs again.
    time.sleep(2)
    d.kill()
    log("colonyd killed -9")
    time.sleep(2)
    d = Daemon("colonyd-slurm", data_s, slurm_args, env=c.env)
    log("colonyd started again")

    # 3. A node failure while a run holds a checkpoint.
    until = time.time() + 120
    j = None
    while time.time() < until and not (j := running_with_checkpoint(exclude=interrupted)):
        time.sleep(0.2)
    if not j:
        fail("no second run was ever running with a checkpoint")
    else:
        log(f"node failure during run {j['sweep']['index']} ({j['progress']}%): slurmd and its jobs killed")
        # Every run on the node dies with it: those Slurm says run now (the daemon, just
        # restarted, may not have read every report yet).
        on_node = set(subprocess.run(["squeue", "-h", "-t", "R", "-o", "%i"], env=c.env, capture_output=True,
                                     text=True).stdout.split())
        c.kill_slurmd()
        _, runs = runs_of(d, sid)
        for r in runs:
            ref = job(d, r["jobID"]).get("executor", "")
            # A run whose result was already in place when the node died had finished: Slurm
            # can still list a job as running in the moment after its run wrote the file.
            done = os.path.exists(os.path.join(data_s, "jobs", r["jobID"], "result.h5"))
            if ref.split(":")[-1] in on_node and not done:
                interrupted.add(r["jobID"])
        log(f"Slurm jobs on the node when it failed: {sorted(on_node)}")
        time.sleep(c.slurmd_timeout + 8)
        node = subprocess.run(["sinfo", "-h", "-o", "%T"], env=c.env, capture_output=True, text=True).stdout.strip()
        log(f"node state after {c.slurmd_timeout + 8} s: {node}; starting slurmd again")
        c.start_slurmd()

    info, runs = wait_final(d, sid, 300)
    log(f"sweep {info['status']}: {info['message']}")
    if info["status"] != "successful" or any(r["status"] != "successful" for r in runs):
        fail(f"sweep ended {info['status']}: {[(r['index'], r['status']) for r in runs]}")
    for r in runs:
        j = job(d, r["jobID"])
        log(f"run {r['index']}: {j['status']}, attempts {j.get('attempts')}, executor {j.get('executor')}, message {j['message'][:90]}")
        if j["jobID"] in interrupted and j.get("attempts", 0) < 2:
            fail(f"run {r['index']} was interrupted but has {j.get('attempts')} attempt(s)")

    # 4. DELETE of a run that Slurm runs: scancel, then dismissed.
    single = dict(sweep["base"], seed=99)
    st, jinfo = http("POST", d.base + "/processes/strip2d/execution", single)
    until = time.time() + 60
    while time.time() < until and job(d, jinfo["jobID"])["status"] != "running":
        time.sleep(0.2)
    time.sleep(1)
    st, dinfo = http("DELETE", d.base + "/jobs/" + jinfo["jobID"])
    until = time.time() + 60
    while time.time() < until and (final := job(d, jinfo["jobID"]))["status"] not in ("dismissed", "successful", "failed"):
        time.sleep(0.2)
    log(f"DELETE of a running Slurm job: {final['status']} ({final['message']})")
    if final["status"] != "dismissed":
        fail(f"DELETE: {final['status']}: {final['message']}")
    q = subprocess.run(["squeue", "-h", "-j", final["executor"].split(":")[1], "-o", "%T"], env=c.env, capture_output=True, text=True)
    if q.stdout.strip() in ("RUNNING", "PENDING"):
        fail(f"DELETE: Slurm still has the job: {q.stdout.strip()}")
    # 5. DELETE of a sweep while one run runs in Slurm and the others wait in its queue: one
    # scancel for them all, every run dismissed, none left in Slurm, none run later.
    long_sweep = {"base": dict(sweep["base"], stop={"time": 20.0}), "seeds": 4}
    st, linfo = http("POST", d.base + "/processes/sweep/execution", long_sweep)
    lsid = linfo["jobID"]
    until = time.time() + 60
    while time.time() < until and runs_of(d, lsid)[0]["status"] != "running":
        time.sleep(0.2)
    st, _ = http("DELETE", d.base + "/jobs/" + lsid)
    until = time.time() + 60
    while time.time() < until and runs_of(d, lsid)[0]["status"] not in ("dismissed", "successful", "failed"):
        time.sleep(0.2)
    linfo, lruns_s = runs_of(d, lsid)
    log(f"DELETE of a sweep in Slurm: {linfo['status']}; runs {[r['status'] for r in lruns_s]}")
    if linfo["status"] != "dismissed" or any(r["status"] != "dismissed" for r in lruns_s):
        fail(f"DELETE of a sweep: {linfo['status']} {[r['status'] for r in lruns_s]}")
    time.sleep(3)
    left = subprocess.run(["squeue", "-h", "-o", "%i %j %T"], env=c.env, capture_output=True, text=True).stdout.strip()
    if left:
        fail(f"DELETE of a sweep: Slurm still has jobs: {left}")
    st, summary = http("GET", f"{d.base}/jobs/{sid}/results/summary.json")
    if st != 200 or len(summary["runs"]) != 4 or summary["counts"].get("successful") != 4:
        fail(f"summary.json: {st} {str(summary)[:300]}")
    d.stop()

# The same sweep on the local executor, and colony run of each run's spec.
data_l = os.path.join(work, "data-local")
dl = Daemon("colonyd-local", data_l, ["--workers", "2", "--threads-per-job", "1"])
st, info = http("POST", dl.base + "/processes/sweep/execution", sweep)
lid = info["jobID"]
linfo, lruns = wait_final(dl, lid, 300)
dl.stop()
log(f"local sweep {linfo['status']}")

refs = []
for r in runs:
    spec = os.path.join(data_s, "jobs", r["jobID"], "spec.json")
    ref = os.path.join(work, f"ref{r['index']}.h5")
    refs.append(subprocess.Popen([colony, "run", spec, "-o", ref, "--quiet", "--threads", "1"]))
for p in refs:
    p.wait()
for r, lr in zip(runs, lruns):
    f_slurm = os.path.join(data_s, "jobs", r["jobID"], "result.h5")
    f_local = os.path.join(data_l, "jobs", lr["jobID"], "result.h5")
    ref = os.path.join(work, f"ref{r['index']}.h5")
    for name, other in (("the local executor's", f_local), ("colony run's", ref)):
        d_ = subprocess.run(["h5diff", "--exclude-path", "/timing", other, f_slurm], capture_output=True, text=True)
        if d_.returncode != 0:
            fail(f"run {r['index']}: the Slurm file differs from {name}: {d_.stdout[-400:]}")
    attempt = re.search(r"\(0\): (\d+)", subprocess.run(["h5dump", "-d", "/timing/attempt", f_slurm], capture_output=True, text=True).stdout)
    n = int(attempt.group(1)) if attempt else 0
    log(f"run {r['index']}: equal to local and to colony run; written by attempt {n}")
    if r["jobID"] in interrupted and n < 2:
        fail(f"run {r['index']} was interrupted but its file was written by attempt {n} (started over?)")
    if os.path.exists(f_slurm + ".partial"):
        fail(f"run {r['index']}: its work folder outlives the result")
if not interrupted:
    fail("no run was interrupted: the test tested nothing")
log(f"{len(failures)} failure(s)")
sys.exit(1 if failures else 0)
