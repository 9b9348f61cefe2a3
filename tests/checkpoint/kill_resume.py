#!/usr/bin/python3
"""kill -9 of `colony run` at 20 moments of one run, each resumed by running the same command
again: every resumed file equals the uninterrupted one (h5diff, /timing aside).

Of the 20 moments, 14 are random wall-clock times over the run, and 6 are the worst ones, hit
exactly by the test hook COLONY_TEST_KILL (engine/output/h5_writer.cpp): in the middle of writing a
checkpoint file (2), of a journal record (2) and of a snapshot's frames in the HDF5 file (2).
After every kill: nothing under the final name. A second kill during the resumed attempt (the
random ones, every other time) must not matter either.
Usage: kill_resume.py COLONY WORKDIR [SEED]
"""
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time

colony, work = sys.argv[1], sys.argv[2]
seed = int(sys.argv[3]) if len(sys.argv) > 3 else int(time.time())
rng = random.Random(seed)
print(f"seed {seed} (kill_resume.py COLONY WORKDIR {seed} repeats these moments)")
shutil.rmtree(work, ignore_errors=True)
os.makedirs(work)
spec = {
    "scene": "strip2d", "seed": 11,
    "params": {"width": 60},
    "stop": {"time": 1.0},
    "output": {"metrics_interval": 0.01, "snapshot_interval": 0.05, "checkpoint_interval": 0.02},
}
spec_path = os.path.join(work, "spec.json")
json.dump(spec, open(spec_path, "w"))
failures = []


def run(out, env=None, kill_after=None):
    """colony run to `out`; kill -9 after kill_after s (None: to the end). Its return code."""
    p = subprocess.Popen([colony, "run", spec_path, "-o", out, "--quiet"], stderr=subprocess.PIPE, text=True,
                         env=dict(os.environ, **(env or {})))
    if kill_after is not None:
        try:
            p.wait(timeout=kill_after)
        except subprocess.TimeoutExpired:
            p.send_signal(signal.SIGKILL)
    _, err = p.communicate()
    return p.returncode, err


def same(a, b):
    r = subprocess.run(["h5diff", "--exclude-path", "/timing", a, b], capture_output=True, text=True)
    return r.returncode == 0, r.stdout[-400:] + r.stderr[-400:]


ref = os.path.join(work, "ref.h5")
t0 = time.time()
rc, err = run(ref)
wall = time.time() - t0
assert rc == 0, err
print(f"uninterrupted: {wall:.2f} s")

moments = [("time", rng.uniform(0.05, 0.9) * wall) for _ in range(14)]
# The hooks count from the start of the run: late enough that a checkpoint precedes them (the
# uninterrupted run takes ~50 checkpoints, ~120 journal records and 21 snapshots).
moments += [("hook", "checkpoint:%d" % rng.randint(3, 30)) for _ in range(2)]
moments += [("hook", "journal:%d" % rng.randint(40, 110)) for _ in range(2)]
moments += [("hook", "snapshot:%d" % rng.randint(6, 19)) for _ in range(2)]
for k, (kind, when) in enumerate(moments):
    out = os.path.join(work, f"run{k}.h5")
    if kind == "time":
        # A loaded machine may run faster or slower than the uninterrupted run did: a run that
        # finished before its moment is tried again at half of it, so that 20 kills happen.
        for _ in range(4):
            rc, err = run(out, kill_after=when)
            if rc == -signal.SIGKILL:
                break
            if os.path.exists(out):
                os.remove(out)
            when /= 2
    else:
        rc, err = run(out, env={"COLONY_TEST_KILL": when})
    killed = rc == -signal.SIGKILL
    if killed and os.path.exists(out):
        # Killed between the commit (the rename) and the process's exit (it writes the XDMF
        # sidecar after): the file under the final name must then be the whole result.
        whole, diff = same(ref, out)
        if not whole:
            failures.append(f"{k} ({kind} {when}): a file under the final name after a kill, not the whole result: {diff}")
    if not killed:
        failures.append(f"{k} ({kind} {when}): never killed (rc {rc}): {err[-300:]}")
    second = None
    if killed and kind == "time" and k % 2 == 0:
        second = rng.uniform(0.05, 0.5) * wall
        rc, err = run(out, kill_after=second)
        resumed = "resuming" in err
    if second is None or rc == -signal.SIGKILL:
        rc, err = run(out)
        resumed = "resuming" in err
    ok, diff = same(ref, out) if rc == 0 else (False, err)
    label = f"{k:2d} kill at {when if kind == 'hook' else f'{when:.2f} s'}" + (f", again at {second:.2f} s" if second else "")
    print(f"{label}: {'killed' if killed else 'finished first'}, {'resumed' if resumed else 'started over'}, "
          f"{'equal' if ok else 'DIFFERENT'}")
    if not ok:
        failures.append(f"{label}: {diff}")
    if kind == "hook" and not (killed and resumed):
        failures.append(f"{label}: the hook did not kill the run, or the run did not resume ({err[-300:]})")
    if os.path.exists(out + ".partial"):
        failures.append(f"{label}: the work folder is left after the result was committed")

for f in failures:
    print("FAIL", f)
sys.exit(1 if failures else 0)
