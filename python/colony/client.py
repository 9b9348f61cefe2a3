"""colonyd over HTTP (OGC API - Processes): submit, wait, follow events, download."""
import json
import os
import sys
import time

import requests

FINAL = {"successful", "failed", "dismissed"}


class ColonyError(RuntimeError):
    """An error answer of colonyd: its problem details (status, title, detail, field)."""

    def __init__(self, status, problem):
        self.status = status
        self.problem = problem if isinstance(problem, dict) else {"detail": str(problem)}
        field = self.problem.get("field")
        super().__init__("%s %s: %s%s" % (status, self.problem.get("title", ""), self.problem.get("detail", ""),
                                          " (field %s)" % field if field else ""))


class Client:
    def __init__(self, url="http://127.0.0.1:8080", token=None, timeout=30):
        self.url = url.rstrip("/")
        self.session = requests.Session()
        self.session.headers["Accept"] = "application/json"
        token = token or os.environ.get("COLONYD_TOKEN")
        if token:
            self.session.headers["Authorization"] = "Bearer " + token
        self.timeout = timeout

    def _get(self, path, **kw):
        r = self.session.get(self.url + path, timeout=self.timeout, **kw)
        if not r.ok:
            raise ColonyError(r.status_code, _problem(r))
        return r

    def processes(self):
        return [p["id"] for p in self._get("/processes", params={"limit": 100}).json()["processes"]]

    def submit(self, spec, scene=None):
        """Queues a run: `spec` is a run spec (dict, or a path to a JSON file). Returns a Job."""
        if isinstance(spec, (str, os.PathLike)):
            with open(spec) as f:
                spec = json.load(f)
        scene = scene or spec.get("scene", "strip2d")
        r = self.session.post("%s/processes/%s/execution" % (self.url, scene), json={"inputs": spec},
                              timeout=self.timeout)
        if r.status_code != 201:
            raise ColonyError(r.status_code, _problem(r))
        return Job(self, r.json()["jobID"])

    def job(self, job_id):
        return Job(self, job_id)

    def jobs(self, **filters):
        return self._get("/jobs", params=filters).json()["jobs"]


class Job:
    def __init__(self, client, job_id):
        self.client = client
        self.id = job_id

    def __repr__(self):
        return "Job(%s)" % self.id

    def status(self):
        """The statusInfo: status, progress, message, metrics, ..."""
        return self.client._get("/jobs/" + self.id).json()

    def wait(self, progress=True, poll=0.5, timeout=None):
        """Waits until the job has finished; a progress bar on stderr. Returns the final statusInfo."""
        start = time.monotonic()
        while True:
            s = self.status()
            if progress:
                _bar(s)
            if s["status"] in FINAL:
                if progress:
                    sys.stderr.write("\n")
                return s
            if timeout is not None and time.monotonic() - start > timeout:
                raise TimeoutError("job %s still %s after %g s" % (self.id, s["status"], timeout))
            time.sleep(poll)

    def events(self):
        """Yields the job's Server-Sent Events as (type, data) until its final status."""
        r = self.client.session.get(self.client.url + "/jobs/" + self.id + "/events", stream=True,
                                    headers={"Accept": "text/event-stream"}, timeout=(self.client.timeout, 120))
        if not r.ok:
            raise ColonyError(r.status_code, _problem(r))
        kind, data = None, []
        for line in r.iter_lines(decode_unicode=True):
            if line is None:
                continue
            if line.startswith(":"):
                continue  # heartbeat
            if line == "":
                if kind and data:
                    payload = json.loads("\n".join(data))
                    yield kind, payload
                    if kind == "status" and payload.get("status") in FINAL:
                        return
                kind, data = None, []
            elif line.startswith("event:"):
                kind = line[6:].strip()
            elif line.startswith("data:"):
                data.append(line[5:].strip())

    def observables(self):
        """Every metrics sample so far, as {name: numpy array} (from the job store; works while it runs)."""
        import numpy as np
        cols, after = {}, 0
        while True:
            d = self.client._get("/jobs/%s/observables" % self.id, params={"after": after}).json()
            for k, v in d["columns"].items():
                cols.setdefault(k, []).extend(v)
            after = d["last"]
            if not d["more"]:
                break
        return {k: np.asarray(v, dtype=float) for k, v in cols.items()}

    def frame_png(self, n=-1, color="growth", width=900, field=True):
        """A server-drawn picture of snapshot n (-1: the newest) as PNG bytes."""
        name = "last" if n < 0 else str(n)
        return self.client._get("/jobs/%s/frames/%s.png" % (self.id, name),
                                params={"color": color, "width": width, "field": "true" if field else "false"}).content

    def download(self, path, name="result.h5"):
        """Streams a result file to `path` (written under a temporary name, then renamed)."""
        r = self.client.session.get("%s/jobs/%s/results/%s" % (self.client.url, self.id, name), stream=True,
                                    timeout=(self.client.timeout, 600))
        if not r.ok:
            raise ColonyError(r.status_code, _problem(r))
        tmp = str(path) + ".part"
        with open(tmp, "wb") as f:
            for chunk in r.iter_content(1 << 20):
                f.write(chunk)
        os.replace(tmp, path)
        return path

    def result(self, path=None):
        """Downloads result.h5 (and its XDMF sidecar beside it) and opens it as a Result."""
        from .result import Result
        path = path or "colony-%s.h5" % self.id
        self.download(path)
        xmf = os.path.splitext(str(path))[0] + ".xmf"
        try:
            self.download(xmf, "result.xmf")
            # The sidecar names the file as colonyd saves it; point it at this download.
            text = open(xmf).read().replace("colony-%s.h5:/" % self.id, os.path.basename(str(path)) + ":/")
            open(xmf, "w").write(text)
        except ColonyError:
            pass
        return Result(path)


def _problem(r):
    try:
        return r.json()
    except ValueError:
        return {"detail": r.text[:500]}


def _bar(s):
    p = int(s.get("progress", 0))
    m = s.get("metrics") or {}
    filled = p * 30 // 100
    extra = ""
    if m:
        extra = "  t = %.3g h  cells = %s" % (m.get("time", 0), m.get("cells", 0))
    sys.stderr.write("\r[%s%s] %3d%% %-10s%s" % ("#" * filled, "." * (30 - filled), p, s["status"], extra))
    sys.stderr.flush()
