#!/usr/bin/python3
"""One-node Slurm cluster in a temporary folder, for tests (stdlib only).

    with Cluster(workdir, cpus=2) as c:
        subprocess.run(["sbatch", "--parsable", script], env=c.env, ...)

Must run as root (munged/slurmd/slurmctld all run as root).  Everything
(munge key/socket, slurm.conf, state, spool, pid and log files) lives in
workdir; the daemons talk over 127.0.0.1 on free ports picked at start().

MEASURED FACTS (Slurm 22.05.8, munge 0.5.15, Debian 12, 2 cores; this
class's defaults: KillWait=5, cred_expire=5, SlurmdTimeout=10,
MessageTimeout=5, SchedulerParameters=sched_interval=1,bf_interval=1,
MinJobAge=600, proctrack/linuxproc)

1. start() until sinfo says "idle": 1.10-1.12 s (3 runs); stop() < 1 s.
2. `sbatch --parsable` prints the job id ("N"; for --array the array job
   id).  RUNNING 0.05-0.9 s after submit (~2 s with Slurm's default
   scheduler intervals).  Two -c1 jobs run side by side on cpus=2; a third
   is "PENDING Priority", then "PENDING Resources".
3. `scontrol requeue ID` (job submitted with --requeue; with --no-requeue:
   rc 1 "Requested operation is presently disabled for job N"): EVERY
   process of the batch step (shell and children) gets SIGCONT+SIGTERM at
   once, SIGKILL KillWait s later (4.7-4.8 s measured with KillWait=5;
   Slurm default 30).  State COMPLETING -> PENDING Reason=BeginTime,
   Restarts=1, EligibleTime = now + cred_expire + 1.  Runs again with the
   SAME job id 6-7 s later (cred_expire 5 is the minimum; Slurm's default
   120 gives 121 s, plus up to 30 s with the default bf_interval).
   SLURM_RESTART_COUNT is unset on the first run, "1" on the second.  The
   -o file is truncated on the rerun unless --open-mode=append.  Requeue
   of a FAILED/COMPLETED job reruns it too; of a pending job: rc 1 "Job
   is pending execution for job N".
4. `scancel ID`: SIGCONT+SIGTERM to every process of the batch step,
   SIGKILL after KillWait; JobState=CANCELLED Reason=None (a cancelled
   pending job keeps its pending Reason).  `scancel --signal=TERM ID`
   delivers NOTHING to a batch-only job (it signals srun steps only) and
   the state is unchanged; `scancel -b --signal=TERM` signals the batch
   shell only, `-f --signal=TERM` the shell and all its children.  If the
   program then exits 0 the job ends COMPLETED (exit!=0: FAILED), never
   CANCELLED.
5. kill_slurmd() mid-run: node "allocated*" (NOT_RESPONDING) after 8-11 s,
   DOWN+NOT_RESPONDING ("down*", sinfo -R "Not responding") and the job
   requeued after 16-19 s: a --requeue job goes straight to PENDING
   (BeginTime, Restarts=1, then "Nodes required for job are DOWN, ...");
   a --no-requeue job ends NODE_FAIL Reason=NodeDown.  start_slurmd():
   node idle in 0.3 s (ReturnToService=2; 1 would also do), job RUNNING
   again 0.6 s later with SLURM_RESTART_COUNT=1.  Needed: JobRequeue=1 or
   sbatch --requeue, ReturnToService>=1, short SlurmdTimeout and
   MessageTimeout (SlurmdTimeout=5 alone gains nothing; MessageTimeout=10
   made it 26-28 s).  If slurmd is restarted BEFORE the node is marked
   down, the node never goes down: the dead job stays RUNNING until
   slurmd's registration shows it missing ("Batch JobId=N missing from
   batch node"), immediately if it started > BatchStartTimeout (10 s)
   before, else at the next check ~60 s later; then requeued as above.
6. `squeue -h -j ID -o '%i %T %r'`:
     pending   "5 PENDING None" (just submitted) / "Priority" / "Resources"
               / "JobHeldUser" (--hold) / "BeginTime" (just requeued)
     running   "1 RUNNING None"       completing: "1 COMPLETING None"
     completed / failed / cancelled / timeout: EMPTY output, rc 0
               (`squeue -t all` shows "1 COMPLETED None", "5 CANCELLED
               JobHeldUser", ...)
     forgotten or never existed: rc 1, stderr "slurm_load_jobs error:
               Invalid job id specified" (`-j 1,9999`: rc 0, 9999 omitted)
   `scontrol show job ID -o`: one line "JobId=1 JobName=... JobState=X
   Reason=Y ... Requeue=1 Restarts=0 BatchFlag=1 Reboot=0 ExitCode=0:0
   ... NodeList=vm ... StdOut=..." with JobState/Reason PENDING/None,
   RUNNING/None, COMPLETED/None ExitCode=0:0, FAILED/NonZeroExitCode
   ExitCode=3:0, CANCELLED/None, TIMEOUT/TimeLimit, NODE_FAIL/NodeDown;
   forgotten: rc 1, same "Invalid job id specified".  Jobs are forgotten
   MinJobAge + up to ~10 s after they end (MinJobAge=2: 11.3 s).
7. `sbatch --array=0-3` works: --parsable prints "1"; squeue shows
   "1_[2-3] PENDING", "1_1 RUNNING", "1_0 RUNNING" (-r: one line per
   task; %A = per-task job id 2,3,.., %F = array job id, %K = task id);
   `squeue -j 1_2` and `scontrol show job 1_3` address one task.  Each
   task has its own JobId (tasks 0,1,2 -> 2,3,4; the last task keeps id 1)
   and SLURM_ARRAY_JOB_ID=1, SLURM_ARRAY_TASK_ID.  All 4 tasks (3 s each)
   done in 6.2 s on 2 cpus.

For a daemon driving sbatch:
 * Slurm signals all processes of the batch step itself, so the batch
   shell need not forward SIGTERM - but bash defers its own traps until a
   foreground child exits, and a bash WITHOUT a trap dies at once: with
   proctrack/linuxproc the child is then re-parented to init and ESCAPES
   (still running after the job is CANCELLED/requeued, never SIGKILLed;
   proctrack/pgid catches it).  Recommended: `exec colony run ...` as the
   last line of the batch script (the program is then the batch step).
 * --signal=B:SIG@N signals only the batch shell (so `exec` the program);
   --signal=SIG@N without B: reaches nobody in a batch-only job.  The
   time-limit checks are coarse: with --time=1 --signal=B:USR1@40, USR1
   came 29 s after start and the TIMEOUT SIGTERM 89 s after start.
 * Run everything as root: the munge socket is in workdir (often 0700).
"""

import atexit
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time

__all__ = ["Cluster", "ClusterError"]


class ClusterError(RuntimeError):
    pass


def _free_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        s.bind(("0.0.0.0", 0))
        return s.getsockname()[1]
    finally:
        s.close()


def _mem_total_mb():
    with open("/proc/meminfo") as f:
        for line in f:
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) // 1024
    return 1024


def _read(path):
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError:
        return b""


def _proc_table():
    """{pid: (ppid, comm)} for every live (non-zombie) process."""
    table = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        pid = int(name)
        stat = _read("/proc/%d/stat" % pid).decode("utf-8", "replace")
        if not stat:
            continue
        # comm is in parentheses and may contain spaces/parentheses
        rpar = stat.rfind(")")
        comm = stat[stat.find("(") + 1:rpar]
        fields = stat[rpar + 2:].split()
        if not fields or fields[0] == "Z":
            continue
        table[pid] = (int(fields[1]), comm)
    return table


def _environ_has(pid, needle):
    return needle in _read("/proc/%d/environ" % pid).split(b"\0")


def _tail(path, n=30):
    lines = _read(path).decode("utf-8", "replace").splitlines()
    return "\n".join(lines[-n:])


class Cluster:
    """A one-node Slurm cluster (slurmctld + slurmd + munged) under workdir.

    Attributes: env (os.environ minus inherited SLURM_* plus SLURM_CONF;
    pass it to sbatch/squeue/scontrol/scancel and to daemons calling them),
    conf_path, workdir, hostname, ctld_port, slurmd_port, startup_seconds,
    ctld_log, slurmd_log, munge_log.  extra_conf lines are appended to
    slurm.conf (a repeated key overrides: "latest value used").
    """

    def __init__(self, workdir, cpus=2, kill_wait=5, min_job_age=600,
                 slurmd_timeout=10, message_timeout=5, cred_expire=5,
                 extra_conf="",
                 start_timeout=60,
                 scheduler_parameters="sched_interval=1,bf_interval=1",
                 proctrack="proctrack/linuxproc"):
        self.workdir = os.path.abspath(workdir)
        self.cpus = int(cpus)
        self.kill_wait = int(kill_wait)
        self.min_job_age = int(min_job_age)
        self.slurmd_timeout = int(slurmd_timeout)
        self.message_timeout = int(message_timeout)
        self.cred_expire = int(cred_expire)
        self.extra_conf = extra_conf
        self.scheduler_parameters = scheduler_parameters
        self.proctrack = proctrack
        self.start_timeout = start_timeout
        self.hostname = socket.gethostname().split(".")[0]
        w = self.workdir
        self.conf_path = os.path.join(w, "slurm.conf")
        self.munge_key = os.path.join(w, "munge.key")
        self.munge_socket = os.path.join(w, "munge.socket")
        self.munge_log = os.path.join(w, "munged.log")
        self.ctld_log = os.path.join(w, "slurmctld.log")
        self.slurmd_log = os.path.join(w, "slurmd.log")
        self.state_dir = os.path.join(w, "state")
        self.spool_dir = os.path.join(w, "spool")
        self.ctld_port = None
        self.slurmd_port = None
        # inherited SLURM_* variables (e.g. when the tests themselves run
        # inside a Slurm job) would confuse sbatch and kill_slurmd()
        self.env = {k: v for k, v in os.environ.items()
                    if not k.startswith("SLURM_")}
        self.env["SLURM_CONF"] = self.conf_path
        self._munged = None
        self._ctld = None
        self._slurmd = None
        self._started = False
        self._out_files = []

    # ------------------------------------------------------------ context
    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()
        return False

    # ------------------------------------------------------------ helpers
    def _run(self, args, timeout=15, check=False):
        return subprocess.run(args, env=self.env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True,
                              timeout=timeout, check=check)

    def _spawn(self, name, args):
        out = open(os.path.join(self.workdir, name + ".out"), "ab")
        self._out_files.append(out)
        return subprocess.Popen(args, env=self.env, stdin=subprocess.DEVNULL,
                                stdout=out, stderr=subprocess.STDOUT,
                                cwd=self.workdir, start_new_session=True)

    def _check_alive(self):
        for name, p, log in (("munged", self._munged, self.munge_log),
                             ("slurmctld", self._ctld, self.ctld_log),
                             ("slurmd", self._slurmd, self.slurmd_log)):
            if p is not None and p.poll() is not None:
                raise ClusterError("%s exited with %s; log tail:\n%s\n%s" % (
                    name, p.returncode, _tail(log),
                    _tail(os.path.join(self.workdir, name + ".out"))))

    def _write_conf(self):
        mem = max(100, int(_mem_total_mb() * 0.9))
        w = self.workdir
        h = self.hostname
        conf = f"""\
# generated by tests/slurm/cluster.py
ClusterName=testcluster
SlurmctldHost={h}(127.0.0.1)
SlurmctldPort={self.ctld_port}
SlurmdPort={self.slurmd_port}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={self.munge_socket},cred_expire={self.cred_expire}
StateSaveLocation={self.state_dir}
SlurmdSpoolDir={self.spool_dir}
SlurmctldPidFile={w}/slurmctld.pid
SlurmdPidFile={w}/slurmd.pid
SlurmctldLogFile={self.ctld_log}
SlurmdLogFile={self.slurmd_log}
SlurmctldDebug=info
SlurmdDebug=info
SlurmdParameters=config_overrides
MailProg=/bin/true
PlugStackConfig={w}/plugstack.conf
ProctrackType={self.proctrack}
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
SchedulerParameters={self.scheduler_parameters}
ReturnToService=2
JobRequeue=1
SlurmdTimeout={self.slurmd_timeout}
SlurmctldTimeout=30
MessageTimeout={self.message_timeout}
InactiveLimit=0
KillWait={self.kill_wait}
MinJobAge={self.min_job_age}
Waittime=0
TmpFS={w}
NodeName={h} NodeAddr=127.0.0.1 NodeHostname={h} CPUs={self.cpus} RealMemory={mem} State=UNKNOWN
PartitionName=debug Nodes={h} Default=YES MaxTime=INFINITE State=UP
{self.extra_conf}
"""
        with open(self.conf_path, "w") as f:
            f.write(conf)
        with open(os.path.join(w, "plugstack.conf"), "w") as f:
            f.write("# no SPANK plugins\n")

    # ------------------------------------------------------------ munge
    def _start_munged(self):
        if not os.path.exists(self.munge_key):
            r = subprocess.run(["mungekey", "-c", "-k", self.munge_key,
                                "-b", "1024"], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT)
            if r.returncode != 0:   # fall back to random bytes
                with open(self.munge_key, "wb") as f:
                    f.write(os.urandom(128))
        os.chmod(self.munge_key, 0o400)
        self._munged = self._spawn("munged", [
            "munged", "-F", "--force",
            "--socket=" + self.munge_socket,
            "--key-file=" + self.munge_key,
            "--pid-file=" + os.path.join(self.workdir, "munged.pid"),
            "--log-file=" + self.munge_log,
            "--seed-file=" + os.path.join(self.workdir, "munged.seed"),
        ])
        deadline = time.time() + 15
        while time.time() < deadline:
            self._check_alive()
            if os.path.exists(self.munge_socket):
                r = subprocess.run(
                    ["munge", "-n", "-S", self.munge_socket],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                if r.returncode == 0:
                    return
            time.sleep(0.05)
        raise ClusterError("munged did not come up:\n" + _tail(self.munge_log))

    # ------------------------------------------------------------ public
    def start(self):
        """Start munged, slurmctld, slurmd; wait until the node is idle."""
        if self._started:
            return self
        if os.geteuid() != 0:
            raise ClusterError("Cluster must run as root")
        t0 = time.time()
        os.makedirs(self.workdir, exist_ok=True)
        os.makedirs(self.state_dir, exist_ok=True)
        os.makedirs(self.spool_dir, exist_ok=True)
        self._started = True
        atexit.register(self.stop)
        try:
            self._start_munged()
            self.ctld_port = _free_port()
            self.slurmd_port = _free_port()
            while self.slurmd_port == self.ctld_port:
                self.slurmd_port = _free_port()
            self._write_conf()
            self._ctld = self._spawn("slurmctld", [
                "slurmctld", "-D", "-f", self.conf_path])
            self.start_slurmd(wait=False)
            self.wait_node(("idle",), timeout=self.start_timeout)
        except BaseException:
            self.stop()
            raise
        self.startup_seconds = time.time() - t0
        return self

    def node_state(self):
        """sinfo's %T of the node, e.g. 'idle', 'mixed', 'down*', or None."""
        try:
            r = self._run(["sinfo", "-h", "-N", "-n", self.hostname,
                           "-o", "%T"], timeout=15)
        except subprocess.TimeoutExpired:
            return None
        if r.returncode != 0:
            return None
        out = r.stdout.strip()
        return out.splitlines()[0] if out else None

    def job_info(self, jobid):
        """`scontrol show job JOBID -o` as a dict (first record; an array
        job gives one record per task/pending range), or None once slurmctld
        has forgotten the job ("Invalid job id specified")."""
        r = self._run(["scontrol", "show", "job", str(jobid), "-o"])
        if r.returncode != 0 or not r.stdout.strip():
            return None
        info = {}
        for tok in r.stdout.splitlines()[0].split():
            k, sep, v = tok.partition("=")
            if sep:
                info[k] = v
        return info

    def wait_node(self, states=("idle",), timeout=60, poll=0.2):
        """Wait until node_state() is one of states; return it."""
        deadline = time.time() + timeout
        st = None
        while time.time() < deadline:
            self._check_alive()
            st = self.node_state()
            if st in states:
                return st
            time.sleep(poll)
        raise ClusterError("node state %r not in %r after %ss\nslurmctld:\n%s"
                           "\nslurmd:\n%s" % (st, states, timeout,
                                              _tail(self.ctld_log),
                                              _tail(self.slurmd_log)))

    def start_slurmd(self, wait=True, timeout=60):
        """(Re)start slurmd; if wait, wait until the node is up again."""
        if self._slurmd is not None and self._slurmd.poll() is None:
            return
        self._slurmd = self._spawn("slurmd", [
            "slurmd", "-D", "-f", self.conf_path, "-N", self.hostname])
        if wait:
            return self.wait_node(("idle", "mixed", "allocated",
                                   "completing"), timeout=timeout)

    def _our_processes(self, include_slurmd=True):
        """pids of this cluster's slurmd, slurmstepds and their descendants
        (job processes), plus processes carrying our SLURM_CONF and a
        SLURM_JOB_ID (jobs that escaped the process tree)."""
        table = _proc_table()
        needle = b"SLURM_CONF=" + self.conf_path.encode()
        roots = set()
        if include_slurmd and self._slurmd is not None \
                and self._slurmd.poll() is None:
            roots.add(self._slurmd.pid)
        for pid, (ppid, comm) in table.items():
            if comm.startswith("slurmstepd") and _environ_has(pid, needle):
                roots.add(pid)
        children = {}
        for pid, (ppid, _) in table.items():
            children.setdefault(ppid, []).append(pid)
        found = set()
        stack = list(roots)
        while stack:
            p = stack.pop()
            if p in found:
                continue
            found.add(p)
            stack.extend(children.get(p, ()))
        me = os.getpid()
        for pid in table:
            if pid in found or pid == me:
                continue
            env = _read("/proc/%d/environ" % pid).split(b"\0")
            if needle in env and any(e.startswith(b"SLURM_JOB_ID=")
                                     for e in env):
                found.add(pid)
        found.discard(me)
        return found

    def _kill_all(self, pids):
        for sig in (signal.SIGSTOP, signal.SIGKILL):
            for pid in pids:
                try:
                    os.kill(pid, sig)
                except ProcessLookupError:
                    pass

    def kill_slurmd(self):
        """Simulate a node crash: SIGKILL slurmd, every slurmstepd of this
        cluster and all job processes (frozen with SIGSTOP first so that no
        slurmstepd can report a job end to slurmctld)."""
        for _ in range(5):
            pids = self._our_processes()
            if not pids:
                break
            self._kill_all(pids)
            time.sleep(0.1)
        if self._slurmd is not None:
            try:
                self._slurmd.wait(10)
            except subprocess.TimeoutExpired:
                pass
        # a killed slurmd leaves its pid file; harmless, slurmd overwrites it

    def _stop_proc(self, p, timeout=10):
        if p is None or p.poll() is not None:
            return
        try:
            p.terminate()
            p.wait(timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                pass
        except ProcessLookupError:
            pass

    def stop(self):
        """Stop slurmd, leftover slurmstepd/job processes, slurmctld and
        munged.  Safe to call more than once."""
        if not self._started:
            return
        self._started = False
        try:
            self._stop_proc(self._slurmd, timeout=5)
            for _ in range(5):
                pids = self._our_processes()
                if not pids:
                    break
                self._kill_all(pids)
                time.sleep(0.1)
            self._stop_proc(self._ctld, timeout=15)
            self._stop_proc(self._munged, timeout=5)
        finally:
            for f in self._out_files:
                try:
                    f.close()
                except OSError:
                    pass
            self._out_files = []
            try:
                atexit.unregister(self.stop)
            except Exception:
                pass


# ---------------------------------------------------------------- script
def _smoke(workdir):
    t0 = time.time()
    with Cluster(workdir) as c:
        print("cluster up in %.1fs (conf %s)" % (time.time() - t0,
                                                 c.conf_path))
        script = os.path.join(workdir, "smoke.sh")
        with open(script, "w") as f:
            f.write("#!/bin/sh\necho hello from $SLURM_JOB_ID on "
                    "$(hostname)\nsleep 2\n")
        ids = []
        for i in range(2):
            r = subprocess.run(
                ["sbatch", "--parsable", "-c", "1",
                 "-o", os.path.join(workdir, "smoke-%j.out"), script],
                env=c.env, stdout=subprocess.PIPE, text=True, check=True,
                cwd=workdir)
            ids.append(r.stdout.strip().split(";")[0])
        print("submitted", ids)
        both_running = False
        deadline = time.time() + 60
        while time.time() < deadline:
            r = subprocess.run(["squeue", "-h", "-o", "%i %T"], env=c.env,
                               stdout=subprocess.PIPE, text=True)
            lines = r.stdout.split()
            if lines.count("RUNNING") == 2:
                both_running = True
            if not r.stdout.strip():
                break
            time.sleep(0.2)
        ok = both_running
        for j in ids:
            r = subprocess.run(["scontrol", "show", "job", j, "-o"],
                               env=c.env, stdout=subprocess.PIPE, text=True)
            state = [t for t in r.stdout.split() if t.startswith("JobState=")]
            out = _read(os.path.join(workdir, "smoke-%s.out" % j)).decode()
            print(j, state, out.strip())
            ok = ok and state == ["JobState=COMPLETED"] and "hello" in out
        print("two jobs ran side by side:", both_running)
    print("smoke test", "OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    if len(sys.argv) > 2:
        sys.exit("usage: cluster.py [WORKDIR]")
    wd = sys.argv[1] if len(sys.argv) == 2 else tempfile.mkdtemp(
        prefix="slurm-test-")
    sys.exit(_smoke(wd))
