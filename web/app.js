// The jobs page: polls GET /jobs, follows running jobs over their event streams
// (GET /jobs/{id}/events) for live progress and metrics, and draws a small chart of front
// position and roughness against time. Plain JS, no build step.
"use strict";

// (token, withToken, api, fmt, FINAL: common.js)
const POLL_MS = 1000;
const MAX_STREAMS = 6;          // open event streams per page (the server caps them too)

const jobs = new Map();         // jobID -> {info, series: [{t, front, rough}], source, row}

function cell(row, cls) {
  const td = document.createElement("td");
  if (cls) td.className = cls;
  row.appendChild(td);
  return td;
}

function makeRow(id) {
  const tr = document.createElement("tr");
  tr.dataset.job = id;
  const c = {};
  for (const k of ["id", "process", "status", "progress", "cells", "time", "front", "rough", "speed",
                   "overlap", "chart", "result", "action"]) c[k] = cell(tr, k);
  const link = document.createElement("a");
  link.className = "job-link";
  link.href = withToken("/jobs/" + id + "?f=html");
  link.textContent = id.slice(0, 8);
  link.title = "the job page: pictures and charts of " + id;
  c.id.appendChild(link);
  c.bar = document.createElement("progress");
  c.bar.max = 100;
  c.progress.appendChild(c.bar);
  c.pct = document.createElement("span");
  c.progress.appendChild(c.pct);
  c.canvas = document.createElement("canvas");
  c.canvas.className = "chart";
  c.canvas.width = 180;
  c.canvas.height = 40;
  c.chart.appendChild(c.canvas);
  tr.cells_ = c;
  return tr;
}

function draw(job) {
  const cv = job.row.cells_.canvas, g = cv.getContext("2d");
  g.clearRect(0, 0, cv.width, cv.height);
  const s = job.series;
  if (s.length < 2) return;
  const t0 = s[0].t, t1 = s[s.length - 1].t || 1;
  const line = (key, color) => {
    let lo = Infinity, hi = -Infinity;
    for (const p of s) { lo = Math.min(lo, p[key]); hi = Math.max(hi, p[key]); }
    if (!(hi > lo)) hi = lo + 1;
    g.strokeStyle = color;
    g.lineWidth = 1.5;
    g.beginPath();
    s.forEach((p, i) => {
      const x = 2 + (cv.width - 4) * (p.t - t0) / (t1 - t0 || 1);
      const y = cv.height - 2 - (cv.height - 4) * (p[key] - lo) / (hi - lo);
      if (i === 0) g.moveTo(x, y); else g.lineTo(x, y);
    });
    g.stroke();
  };
  line("front", "#1f77b4");
  line("rough", "#e0701a");
}

function render(job) {
  const info = job.info, c = job.row.cells_;
  c.process.textContent = info.processID;
  c.status.textContent = info.status;
  c.status.className = "status status-" + info.status;
  c.status.title = info.message || "";
  const resumed = resumeNote(info);
  if (resumed) {
    const small = document.createElement("small");
    small.className = "resume-note";
    small.textContent = resumed;
    c.status.append(document.createElement("br"), small);
  }
  c.bar.value = info.progress || 0;
  c.pct.textContent = " " + (info.progress || 0) + "%";
  const m = info.metrics || {};
  const p = info.progress_detail || {};
  c.cells.textContent = m.cells !== undefined ? m.cells : (p.cells !== undefined ? p.cells : "");
  c.time.textContent = fmt(m.time !== undefined ? m.time : p.time);
  c.front.textContent = fmt(m.front_position);
  c.rough.textContent = fmt(m.roughness);
  c.speed.textContent = fmt(m.speed);
  c.overlap.textContent = fmt(m.max_overlap);
  c.result.textContent = "";
  const link = (info.links || []).find(l => l.type === "application/x-hdf5");
  if (link) {
    const a = document.createElement("a");
    a.href = withToken(link.href);
    a.textContent = "result.h5";
    a.className = "result-link";
    c.result.appendChild(a);
  }
  c.action.textContent = "";
  if (!FINAL.has(info.status)) {
    const b = document.createElement("button");
    b.className = "cancel";
    b.textContent = "cancel";
    b.onclick = async () => { b.disabled = true; await api("DELETE", "/jobs/" + info.jobID); poll(); };
    c.action.appendChild(b);
  }
  job.row.dataset.samples = job.series.length;  // for tests: samples the chart holds
  job.row.dataset.status = info.status;
  draw(job);
}

function addSample(job, m) {
  job.series.push({ t: m.time, front: m.front_position, rough: m.roughness });
  job.info.metrics = m;
}

function openStream(job) {
  if (job.source || job.loaded) return;
  let open = 0;
  for (const j of jobs.values()) if (j.source) open++;
  if (open >= MAX_STREAMS) return;
  job.series = [];
  const es = new EventSource(withToken("/jobs/" + job.info.jobID + "/events"));
  job.source = es;
  es.addEventListener("metrics", ev => { addSample(job, JSON.parse(ev.data)); render(job); });
  es.addEventListener("progress", ev => {
    const p = JSON.parse(ev.data);
    job.info.progress = Math.floor(p.percent);
    job.info.progress_detail = p;
    render(job);
  });
  es.addEventListener("status", ev => {
    job.info = Object.assign(job.info, JSON.parse(ev.data));
    render(job);
    if (FINAL.has(job.info.status)) { es.close(); job.source = null; job.loaded = true; }
  });
  es.onerror = () => { if (FINAL.has(job.info.status)) { es.close(); job.source = null; job.loaded = true; } };
}

async function poll() {
  const r = await api("GET", "/jobs?limit=50");
  const summary = document.getElementById("summary");
  if (!r.ok) { summary.textContent = "GET /jobs: " + r.status + " " + ((r.data && r.data.detail) || ""); return; }
  const tbody = document.querySelector("#jobs tbody");
  const counts = {};
  r.data.jobs.forEach((info, i) => {
    counts[info.status] = (counts[info.status] || 0) + 1;
    let job = jobs.get(info.jobID);
    if (!job) {
      job = { info, series: [], source: null, loaded: false, row: makeRow(info.jobID) };
      jobs.set(info.jobID, job);
    } else {
      const metrics = job.info.metrics;
      // Another attempt (the daemon stopped, the job resumed from its checkpoint): its samples
      // are renumbered from the rebuilt result, so the stream starts over from the first.
      const resumed = info.attempts !== job.info.attempts;
      job.info = info;
      if (resumed && job.source) {
        job.source.close();
        job.source = null;
        job.series = [];
      } else if (job.source && metrics) {
        job.info.metrics = metrics;  // the stream is ahead of the poll
      }
    }
    if (tbody.children[i] !== job.row) tbody.insertBefore(job.row, tbody.children[i] || null);
    if (i < 12) openStream(job);
    render(job);
  });
  summary.textContent = r.data.jobs.length === 0 ? "no jobs yet" :
    Object.entries(counts).map(([s, n]) => n + " " + s).join(" · ");
}

async function setupForm() {
  const r = await api("GET", "/processes");
  const sel = document.getElementById("process");
  if (r.ok) for (const p of r.data.processes) {
    const o = document.createElement("option");
    o.value = o.textContent = p.id;
    sel.appendChild(o);
  }
  document.getElementById("submit-form").onsubmit = async ev => {
    ev.preventDefault();
    const out = document.getElementById("submit-result");
    const res = await api("POST", "/processes/" + sel.value + "/execution", document.getElementById("spec").value);
    out.textContent = res.ok ? "accepted: " + res.data.jobID
                             : res.status + ": " + (res.data && (res.data.detail || res.data.title));
    poll();
  };
}

setupForm();
poll();
setInterval(poll, POLL_MS);
