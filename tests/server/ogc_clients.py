#!/usr/bin/python3
"""colonyd as OGC API - Processes 1.0 clients see it.

Starts its own colonyd on 127.0.0.1 (a free port, a temporary data dir) and stops it. Checks:
  * OWSLib (Debian's python3-owslib): landing page, conformance, api(), processes, process
    descriptions (their input schemas in the OpenAPI 3.0 dialect the standard prescribes);
  * /api is a valid OpenAPI 3.0 document for swagger-parser (npm, tests/openapi);
  * the job lifecycle over plain HTTP as the standard's abstract test suite describes it:
    execute (201, absolute Location, statusInfo), status, results, a failed job's results (an
    exception), result-not-ready, no-such-job, dismiss; Prefer: respond-async; outputs;
  * /jobs with type, processID, status, datetime, minDuration, maxDuration and limit, and its
    next / prev links.
Usage: ogc_clients.py COLONYD NODE_VALIDATOR_DIR
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request

colonyd, validator_dir = sys.argv[1], sys.argv[2]
checks = {"passed": 0, "failed": 0}


def check(name, ok, detail=""):
    if ok:
        checks["passed"] += 1
    else:
        checks["failed"] += 1
        print(f"FAIL {name}: {detail}")


def http(method, url, body=None, headers=None):
    req = urllib.request.Request(url, method=method, data=None if body is None else body.encode(),
                                 headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def get_json(url):
    status, headers, body = http("GET", url)
    return status, headers, json.loads(body) if body else None


def wait_final(base, job, timeout_s=30):
    """The job's statusInfo once it has finished (or the last one seen)."""
    until = time.time() + timeout_s
    while True:
        _, _, st = get_json(base + f"/jobs/{job}")
        if st["status"] in ("successful", "failed", "dismissed") or time.time() > until:
            return st
        time.sleep(0.05)


data = tempfile.mkdtemp(prefix="colony_ogc_")
port_file = os.path.join(data, "port")
log = open(os.path.join(data, "log"), "w")
daemon = subprocess.Popen([colonyd, "--port", "0", "--port-file", port_file, "--data-dir", os.path.join(data, "d"),
                           "--workers", "2"], stderr=log)
try:
    for _ in range(200):
        if os.path.exists(port_file):
            break
        time.sleep(0.05)
    base = f"http://127.0.0.1:{open(port_file).read().strip()}"

    # --- OWSLib -------------------------------------------------------------------------------
    from owslib.ogcapi.processes import Processes

    p = Processes(base + "/")
    check("owslib landing links", any(l["rel"] == "service-desc" for l in p.links), p.links)
    conf = p.conformance()
    core = "http://www.opengis.net/spec/ogcapi-processes-1/1.0/conf/core"
    check("owslib conformance", core in conf["conformsTo"], conf)
    api = p.api()  # follows the landing page's service-desc link: needs an absolute href
    check("owslib api()", api.get("openapi", "").startswith("3.0"), str(api)[:200])
    procs = p.processes()  # OWSLib 0.27 returns the document: {"processes": [...], "links": [...]}
    ids = [x["id"] for x in procs["processes"]]
    check("owslib processes", "strip2d" in ids and "radial2d" in ids, ids)
    check("processes default limit 10", len(ids) <= 10, len(ids))
    for pid in ids:
        d = p.process(pid)
        check(f"owslib process {pid}", d["id"] == pid and "inputs" in d, d.get("id"))
        # The dialect: one type per schema (nullable for null), boolean exclusiveMinimum, no
        # 2020-12-only keywords, no extensions at the schema level.
        bad = []

        def walk(path, s):
            if not isinstance(s, dict):
                return
            for k, v in s.items():
                if k.startswith("x-") or k in ("$schema", "$id", "const", "examples", "if", "then"):
                    bad.append(f"{path}.{k}")
                if k == "type" and not isinstance(v, str):
                    bad.append(f"{path}.type={v}")
                if k == "exclusiveMinimum" and not isinstance(v, bool):
                    bad.append(f"{path}.exclusiveMinimum={v}")
            for sub in s.get("properties", {}).values():
                walk(path + ".properties", sub)

        for name, inp in d["inputs"].items():
            walk(f"{pid}.{name}", inp["schema"])
        check(f"{pid} input schemas in the OpenAPI 3.0 dialect", not bad, bad[:5])
        if pid == "sweep":  # its inputs are the sweep spec's members; its base is a run spec
            check("sweep inputs", {"base", "axes", "seeds"} <= set(d["inputs"]) and d["inputs"]["base"]["minOccurs"] == 1, list(d["inputs"]))
        else:
            check(f"{pid} scene default", d["inputs"]["scene"]["schema"].get("default") == pid, d["inputs"]["scene"]["schema"])

    # --- /api with a real OpenAPI 3.0 validator ----------------------------------------------
    _, _, raw_api = http("GET", base + "/api")
    api_file = os.path.join(data, "api.json")
    open(api_file, "wb").write(raw_api)
    v = subprocess.run(["node", os.path.join(validator_dir, "validate.js"), api_file], capture_output=True, text=True)
    check("swagger-parser validates /api", v.returncode == 0, v.stderr.strip()[:500])

    # --- /processes limit ---------------------------------------------------------------------
    _, _, pl = get_json(base + "/processes?limit=2")
    check("processes limit=2", len(pl["processes"]) == 2, len(pl["processes"]))
    nxt = [l["href"] for l in pl["links"] if l["rel"] == "next"]
    check("processes next link", len(nxt) == 1 and nxt[0].startswith("http://"), pl["links"])
    _, _, pl2 = get_json(nxt[0])
    check("processes next page", [x["id"] for x in pl2["processes"]] == ids[2:4], pl2["processes"])

    # --- the job lifecycle (abstract test suite, Core) ---------------------------------------
    spec = {"stop": {"time": 0.05}, "params": {"width": 40}, "output": {"snapshot_interval": 0.05}}
    status, headers, body = http("POST", base + "/processes/strip2d/execution",
                                 json.dumps({"inputs": spec, "outputs": {"result.h5": {"transmissionMode": "reference"}},
                                             "response": "document"}),
                                 {"Content-Type": "application/json", "Prefer": "respond-async"})
    info = json.loads(body)
    check("execute 201", status == 201, (status, body[:300]))
    check("execute Location absolute", headers.get("Location") == f"{base}/jobs/{info.get('jobID')}", headers.get("Location"))
    check("Preference-Applied", headers.get("Preference-Applied") == "respond-async", headers)
    for field in ("jobID", "status", "type", "processID"):
        check(f"statusInfo has {field}", field in info, info)
    check("statusInfo type", info.get("type") == "process", info)
    job = info["jobID"]
    status, _, nr = get_json(base + f"/jobs/{job}/results")
    if status == 404:  # a fast job may be done already
        check("result-not-ready type", nr["type"].endswith("/result-not-ready"), nr)
    st = wait_final(base, job)
    check("job successful", st["status"] == "successful", st)
    status, _, results = get_json(base + f"/jobs/{job}/results")
    check("results 200", status == 200 and results["result.h5"]["href"].startswith("http://"), results)
    status, headers, h5 = http("GET", results["result.h5"]["href"])
    check("result file", status == 200 and h5[:8] == b"\x89HDF\r\n\x1a\n", (status, h5[:8]))
    status, _, ns = get_json(base + "/jobs/" + "0" * 32)
    check("no-such-job", status == 404 and ns["type"].endswith("/no-such-job"), ns)
    status, _, ns = get_json(base + "/jobs/" + "0" * 32 + "/results")
    check("no-such-job results", status == 404 and ns["type"].endswith("/no-such-job"), ns)
    for bad_body, field in ((json.dumps({"inputs": spec, "outputs": {"movie.mp4": {}}}), "outputs.movie.mp4"),
                            (json.dumps({"inputs": spec, "mode": "sync"}), "mode")):
        status, _, b = http("POST", base + "/processes/strip2d/execution", bad_body, {"Content-Type": "application/json"})
        check(f"execute refuses {field}", status == 400 and json.loads(b).get("field") == field, (status, b[:200]))
    status, _, b = http("POST", base + "/processes/strip2d/execution", json.dumps({"inputs": spec, "mode": "async"}),
                        {"Content-Type": "application/json"})
    check("execute mode async", status == 201, (status, b[:200]))

    # A failed job: its results are an exception.
    unstable = {"params": {"width": 30}, "numerics": {"integrator": "explicit_euler", "dt": 2e-4}, "stop": {"time": 0.5}}
    status, _, b = http("POST", base + "/processes/strip2d/execution", json.dumps(unstable), {"Content-Type": "application/json"})
    failed = json.loads(b)["jobID"]
    st = wait_final(base, failed)
    check("unstable job failed", st["status"] == "failed", st)
    status, headers, b = http("GET", base + f"/jobs/{failed}/results")
    exc = json.loads(b)
    check("failed results are an exception", status == 500 and headers.get("Content-Type") == "application/problem+json"
          and "type" in exc and "unstable" in exc.get("detail", ""), (status, exc))
    check("failed results link the partial file", any(l["rel"] == "enclosure" for l in exc.get("links", [])), exc)

    # Dismiss a queued or running job.
    long_spec = {"stop": {"time": 5}, "params": {"width": 60}}
    status, _, b = http("POST", base + "/processes/strip2d/execution", json.dumps(long_spec), {"Content-Type": "application/json"})
    long_id = json.loads(b)["jobID"]
    status, _, b = http("DELETE", base + f"/jobs/{long_id}")
    check("dismiss", status == 200 and json.loads(b)["status"] == "dismissed", (status, b[:200]))

    # --- /jobs filters and paging ----------------------------------------------------------
    _, _, allj = get_json(base + "/jobs?limit=100")
    n = len(allj["jobs"])
    check("jobs listed", n == 4, n)  # the lifecycle job, the async-mode one, the failed one, the dismissed one
    _, _, d10 = get_json(base + "/jobs")
    check("jobs default limit 10", len(d10["jobs"]) == min(n, 10), len(d10["jobs"]))
    _, _, t = get_json(base + "/jobs?type=process")
    check("type=process", len(t["jobs"]) == min(n, 10), len(t["jobs"]))
    status, _, _ = get_json(base + "/jobs?type=workflow")
    check("type=workflow refused", status == 400, status)
    _, _, f = get_json(base + "/jobs?status=failed&processID=strip2d")
    check("status filter", [j["jobID"] for j in f["jobs"]] == [failed], f["jobs"])
    _, _, f = get_json(base + "/jobs?processID=radial2d")
    check("processID filter", f["jobs"] == [], f["jobs"])
    created = [j["created"] for j in allj["jobs"]]
    newest, oldest = created[0], created[-1]
    _, _, f = get_json(base + "/jobs?limit=100&datetime=" + urllib.request.quote(f"{oldest}/.."))
    check("datetime open end", len(f["jobs"]) == n, len(f["jobs"]))
    _, _, f = get_json(base + "/jobs?limit=100&datetime=" + urllib.request.quote(f"../{oldest}"))
    check("datetime open start", [j["created"] for j in f["jobs"]] == [oldest], f["jobs"])
    _, _, f = get_json(base + "/jobs?limit=100&datetime=" + urllib.request.quote("2000-01-01T00:00:00Z/2000-01-02T00:00:00+01:00"))
    check("datetime closed, none", f["jobs"] == [], f["jobs"])
    status, _, _ = get_json(base + "/jobs?datetime=yesterday")
    check("datetime malformed", status == 400, status)
    _, _, f = get_json(base + "/jobs?limit=100&minDuration=0")
    started = [j for j in allj["jobs"] if j.get("started")]
    check("minDuration=0: the started jobs", len(f["jobs"]) == len(started), (len(f["jobs"]), len(started)))
    _, _, f = get_json(base + "/jobs?limit=100&minDuration=100000")
    check("minDuration large: none", f["jobs"] == [], f["jobs"])
    _, _, f = get_json(base + "/jobs?limit=100&maxDuration=100000")
    check("maxDuration large: the started jobs", len(f["jobs"]) == len(started), len(f["jobs"]))
    # Paging with limit=2 over every job: next until there is none, never to an empty page;
    # self keeps the query; prev leads back.
    url, seen, pages = base + "/jobs?limit=2&type=process", [], []
    while url:
        _, _, page = get_json(url)
        check("no empty page", len(page["jobs"]) > 0, url)
        selfs = [l["href"] for l in page["links"] if l["rel"] == "self"]
        check("self keeps the query", selfs and "type=process" in selfs[0] and "limit=2" in selfs[0], selfs)
        seen += [j["jobID"] for j in page["jobs"]]
        pages.append(page)
        nx = [l["href"] for l in page["links"] if l["rel"] == "next"]
        url = nx[0] if nx else None
        if len(pages) > 10:
            break
    check("paging visits every job once", seen == [j["jobID"] for j in allj["jobs"]], (seen, n))
    check("first page has no prev", not any(l["rel"] == "prev" for l in pages[0]["links"]), pages[0]["links"])
    prev = [l["href"] for l in pages[-1]["links"] if l["rel"] == "prev"]
    check("last page has prev", len(prev) == 1, pages[-1]["links"])
    if prev:
        _, _, back = get_json(prev[0])
        check("prev returns the page before", [j["jobID"] for j in back["jobs"]] == [j["jobID"] for j in pages[-2]["jobs"]],
              back["jobs"])
finally:
    daemon.terminate()
    try:
        daemon.wait(30)
    except subprocess.TimeoutExpired:
        daemon.kill()
    log.close()
    if checks["failed"]:
        print(open(os.path.join(data, "log")).read()[-3000:])
    shutil.rmtree(data, ignore_errors=True)

print(f"ogc: {checks['passed']} passed, {checks['failed']} failed")
sys.exit(1 if checks["failed"] else 0)
