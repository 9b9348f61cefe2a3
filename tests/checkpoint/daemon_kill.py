#!/usr/bin/python3
"""kill -9 of colonyd at random moments while its jobs run: restarted each time on the same data
dir, every job ends successful with a file equal (h5diff, /timing aside) to `colony run` of its
spec, and the jobs that were interrupted resumed (attempts > 1, a checkpoint reported), never
started over from step 0. A continuation (POST /jobs/{id}/continuation) of a finished job is a
new job whose file starts where its parent's ended and names it.
Starts its own daemons on 127.0.0.1 (a free port each time) and stops them.
Usage: daemon_kill.py COLONYD COLONY WORKDIR [SEED]
"""
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request

colonyd, colony, work = sys.argv[1], sys.argv[2], sys.argv[3]
seed = int(sys.argv[4]) if len(sys.argv) > 4 else int(time.time())
rng = random.Random(seed)
print(f"seed {seed}")
shutil.rmtree(work, ignore_errors=True)
os.makedirs(work)
data = os.path.join(work, "data")
failures = []


def fail(what):
    print("FAIL", what)
    failures.append(what)


def http(method, url, body=None):
    req = urllib.request.Request(url, method=method, data=None if body is None else json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"} if body is not None else {})
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, json.loads(r.read() or b"null")
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read() or b"null")


class Daemon:
    def __init__(self):
        port_file = os.path.join(work, "port")
        if os.path.exists(port_file):
            os.remove(port_file)
        self.log = open(os.path.join(work, "colonyd.log"), "a")
        self.p = subprocess.Popen([colonyd, "--port", "0", "--port-file", port_file, "--data-dir", data,
                                   "--workers", "2", "--threads-per-job", "1"], stderr=self.log)
        for _ in range(400):
            if os.path.exists(port_file):
                break
            time.sleep(0.025)
        self.base = "http://127.0.0.1:" + open(port_file).read().strip()

    def kill(self):
        self.p.send_signal(signal.SIGKILL)
        self.p.wait()

    def stop(self):
        self.p.send_signal(signal.SIGTERM)
        self.p.wait(timeout=60)


def spec(seed_):
    return {"scene": "strip2d", "seed": seed_, "params": {"width": 60}, "stop": {"time": 1.2},
            "output": {"metrics_interval": 0.01, "snapshot_interval": 0.1, "checkpoint_interval": 0.05}}


specs = [spec(s) for s in (21, 22, 23, 24)]
d = Daemon()
ids = []
for s in specs:
    st, info = http("POST", d.base + "/processes/strip2d/execution", s)
    assert st == 201, (st, info)
    ids.append(info["jobID"])

# Kill it at random moments while the jobs run (each job alone takes ~3 s here, two at a time).
kills = 0
deadline = time.time() + 240
while time.time() < deadline:
    time.sleep(rng.uniform(0.4, 1.6))
    st, lst = http("GET", d.base + "/jobs?limit=100")
    if all(j["status"] in ("successful", "failed", "dismissed") for j in lst["jobs"]) and len(lst["jobs"]) >= len(ids):
        break
    d.kill()
    kills += 1
    d = Daemon()
print(f"{kills} kills of the daemon")
if kills < 3:
    fail(f"only {kills} kills happened: the jobs finished too soon to test anything")

for job in ids:
    until = time.time() + 120
    while True:
        st, info = http("GET", d.base + "/jobs/" + job)
        if info["status"] in ("successful", "failed", "dismissed") or time.time() > until:
            break
        time.sleep(0.1)
    print(f"job {job[:8]}: {info['status']}, attempts {info.get('attempts')}, checkpoint {info.get('checkpoint')}")
    if info["status"] != "successful":
        fail(f"job {job}: {info['status']}: {info.get('message')}")
        continue
    if info.get("attempts", 0) > 1 and not info.get("checkpoint"):
        fail(f"job {job}: {info['attempts']} attempts and no checkpoint reported")

interrupted = 0
for k, job in enumerate(ids):
    result = os.path.join(data, "jobs", job, "result.h5")
    spec_path = os.path.join(work, f"spec{k}.json")
    json.dump(specs[k], open(spec_path, "w"))
    ref = os.path.join(work, f"ref{k}.h5")
    subprocess.run([colony, "run", spec_path, "-o", ref, "--quiet"], check=True, capture_output=True)
    r = subprocess.run(["h5diff", "--exclude-path", "/timing", ref, result], capture_output=True, text=True)
    if r.returncode != 0:
        fail(f"job {job}: its file differs from colony run's: {r.stdout[-300:]}")
    dump = subprocess.run(["h5dump", "-d", "/timing/attempt", result], capture_output=True, text=True).stdout
    attempt = re.search(r"\(0\): (\d+)", dump)
    if not attempt:
        fail(f"job {job}: no /timing/attempt in its file: {dump[-300:]}")
    elif int(attempt.group(1)) > 1:
        interrupted += 1
    if os.path.exists(result + ".partial"):
        fail(f"job {job}: its work folder outlives the result")
print(f"{interrupted} of {len(ids)} files were written by a resumed attempt")
if interrupted == 0:
    fail("no job was ever resumed: the kills tested nothing")

# A continuation of the first job: a new job from where it ended.
st, info = http("POST", d.base + f"/jobs/{ids[0]}/continuation", {"stop": {"time": 1.5}})
if st != 201:
    fail(f"continuation: {st} {info}")
else:
    child = info["jobID"]
    until = time.time() + 60
    while info["status"] not in ("successful", "failed", "dismissed") and time.time() < until:
        time.sleep(0.1)
        st, info = http("GET", d.base + "/jobs/" + child)
    if info["status"] != "successful" or info.get("continues") != ids[0]:
        fail(f"continuation: {info}")
    f = os.path.join(data, "jobs", child, "result.h5")
    t = subprocess.run(["h5dump", "-d", "/observables/cells/time", f], capture_output=True, text=True).stdout
    parent = subprocess.run(["h5dump", "-a", "/parameters/parent/job", f], capture_output=True, text=True).stdout
    if "(0): 1.2," not in t or ids[0] not in parent:
        fail(f"continuation: its file does not start at the parent's end or does not name it: {t[:300]} {parent[:300]}")
for bad, why in [({"stop": {"time": 0.5}}, "stop.time"), ({"stop": {"tim": 2}}, "stop.tim"), ({"stp": {}}, "stp")]:
    st, info = http("POST", d.base + f"/jobs/{ids[1]}/continuation", bad)
    if st != 400 or info.get("field") != why:
        fail(f"continuation {bad}: {st} {info} (expected 400 naming {why})")
st, info = http("POST", d.base + "/jobs/00000000000000000000000000000000/continuation", {"stop": {"time": 3}})
if st != 404:
    fail(f"continuation of no job: {st}")
d.stop()
sys.exit(1 if failures else 0)
