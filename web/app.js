// The jobs page: polls GET /jobs, follows running jobs over their event streams
// (GET /jobs/{id}/events) for live progress and metrics, and draws a small chart of front
// position and roughness against time. Plain JS, no build step.
"use strict";

// (token, withToken, api, fmt, FINAL: common.js)
const POLL_MS = 1000;
const MAX_STREAMS = 6;          // open event streams per page (the server caps them too)

const jobs = new Map();         // jobID -> {info, series: [{t, front, rough}], source, row}
// /?open=ID: that sweep's row starts expanded (a link to a sweep's chart).
const OPEN = new URLSearchParams(location.search).get("open");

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
  if (info.processID === "sweep") renderSweep(job);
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

// ---- sweeps: one row, which expands to a chart of an observable against an axis (mean over
// seeds, bars: standard error) and a table of its runs, from GET /jobs/{id}/results/summary.json.

function renderSweep(job) {
  const c = job.row.cells_, info = job.info, sw = info.sweep || {};
  job.row.classList.add("sweep-row");
  if (!c.toggle) {
    c.toggle = document.createElement("button");
    c.toggle.className = "toggle";
    c.toggle.onclick = () => { job.open = !job.open; job.summaryAt = 0; render(job); };
    c.id.prepend(c.toggle, " ");
  }
  c.toggle.textContent = (job.open ? "▾ " : "▸ ") + (sw.runs || 0) + " runs";
  c.toggle.title = "show the sweep's chart and its runs";
  c.canvas.style.display = "none";
  c.cells.textContent = c.time.textContent = c.front.textContent = c.rough.textContent = "";
  c.speed.textContent = c.overlap.textContent = "";
  c.result.textContent = "";
  const a = document.createElement("a");
  a.href = withToken("/jobs/" + info.jobID + "/results/summary.csv");
  a.textContent = "summary.csv";
  c.result.appendChild(a);
  if (!job.detail) {
    job.detail = document.createElement("tr");
    job.detail.className = "sweep-detail";
    const td = document.createElement("td");
    td.colSpan = 13;
    td.innerHTML = '<div class="sweep-controls"><label>observable <select class="obs"></select></label> ' +
      '<label>against <select class="axis"></select></label> <label><input type="checkbox" class="loglog"> log-log ' +
      '(power-law fit)</label> <span class="sweep-note"></span></div>' +
      '<canvas class="sweep-chart" width="640" height="300"></canvas><table class="runs"><thead></thead><tbody></tbody></table>';
    job.detail.appendChild(td);
    td.querySelector(".loglog").checked = new URLSearchParams(location.search).has("loglog");
    td.querySelector(".obs").onchange = td.querySelector(".axis").onchange =
      td.querySelector(".loglog").onchange = () => drawSweep(job);
  }
  if (job.open && job.row.nextSibling !== job.detail) job.row.after(job.detail);
  if (!job.open && job.detail.parentNode) job.detail.remove();
  job.detail.hidden = !job.open;
  const due = !job.summaryAt || (!FINAL.has(info.status) && Date.now() - job.summaryAt > 3000) ||
              (FINAL.has(info.status) && !job.summaryFinal);
  if (job.open && due && !job.loading) loadSummary(job);
}

async function loadSummary(job) {
  job.loading = true;
  const r = await api("GET", "/jobs/" + job.info.jobID + "/results/summary.json");
  job.loading = false;
  job.summaryAt = Date.now();
  if (!r.ok) return;
  job.summary = r.data;
  job.summaryFinal = FINAL.has(r.data.status);
  const td = job.detail.firstChild, obs = td.querySelector(".obs"), axis = td.querySelector(".axis");
  if (!obs.options.length) {
    for (const n of r.data.sweep.observables) obs.add(new Option(n, n));
    for (const a of r.data.sweep.axes) axis.add(new Option(a.field, a.field));
  }
  drawSweep(job);
}

const UNITS = { front_speed: "µm/h", roughness: "µm²", wall_seconds: "s", final_time: "h", final_cells: "" };

function drawSweep(job) {
  const s = job.summary, td = job.detail.firstChild;
  if (!s) return;
  const obs = td.querySelector(".obs").value, field = td.querySelector(".axis").value;
  const cv = td.querySelector(".sweep-chart"), g = cv.getContext("2d");
  g.clearRect(0, 0, cv.width, cv.height);
  // One series per combination of the other axes' values.
  const groups = new Map();
  for (const p of s.points) {
    const key = Object.entries(p.axes).filter(([k]) => k !== field).map(([k, v]) => k + " = " + v).join(", ");
    const a = p.observables[obs];
    if (!groups.has(key)) groups.set(key, []);
    if (a && a.mean !== null && typeof p.axes[field] === "number")
      groups.get(key).push({ x: p.axes[field], y: a.mean, e: a.se || 0, n: a.n });
  }
  const pts = [...groups.values()].flat();
  const note = td.querySelector(".sweep-note");
  note.textContent = (s.counts.successful || 0) + " of " + s.runs.length + " runs successful; " +
    "window " + s.sweep.window.from + "-" + s.sweep.window.to + " of each run's time";
  const L = 64, R = 12, T = 24, B = 40, W = cv.width - L - R, H = cv.height - T - B;
  g.font = "12px system-ui, sans-serif";
  g.fillStyle = "#333";
  g.strokeStyle = "#999";
  g.strokeRect(L, T, W, H);
  g.fillText(obs + (UNITS[obs] ? " (" + UNITS[obs] + ")" : "") + ": mean over seeds ± standard error", L, 14);
  g.fillText(field, L + W / 2 - 20, cv.height - 6);
  if (!pts.length) { g.fillText("no finished runs yet", L + 20, T + H / 2); return; }
  const loglog = td.querySelector(".loglog").checked && pts.every(p => p.x > 0 && p.y > 0);
  const xs = pts.map(p => p.x), logx = loglog || (Math.min(...xs) > 0 && Math.max(...xs) / Math.min(...xs) > 9);
  const fx = v => logx ? Math.log10(v) : v, fy = v => loglog ? Math.log10(Math.max(v, 1e-300)) : v;
  let x0 = Math.min(...xs.map(fx)), x1 = Math.max(...xs.map(fx));
  if (x1 === x0) { x0 -= 1; x1 += 1; }
  const pad = (x1 - x0) * 0.06;
  x0 -= pad; x1 += pad;
  let y0 = Math.min(...pts.map(p => fy(p.y - p.e > 0 || !loglog ? p.y - p.e : p.y))), y1 = Math.max(...pts.map(p => fy(p.y + p.e)));
  if (y1 === y0) { y0 -= 1; y1 += 1; }
  const ypad = (y1 - y0) * 0.08;
  y0 -= ypad; y1 += ypad;
  const X = v => L + W * (fx(v) - x0) / (x1 - x0), Y = v => T + H - H * (fy(v) - y0) / (y1 - y0);
  for (let k = 0; k <= 4; k++) {
    const yv = y0 + (y1 - y0) * k / 4;
    g.fillText(fmt(loglog ? Math.pow(10, yv) : yv), 4, T + H - H * k / 4 + 4);
  }
  for (const v of [...new Set(xs)]) g.fillText(fmt(v), X(v) - 14, T + H + 14);
  const colours = ["#1f77b4", "#e0701a", "#2ca02c", "#d62728", "#9467bd", "#8c564b"];
  [...groups.entries()].forEach(([key, list], i) => {
    list.sort((a, b) => a.x - b.x);
    g.strokeStyle = g.fillStyle = colours[i % colours.length];
    g.lineWidth = 1.5;
    g.beginPath();
    list.forEach((p, j) => { if (j === 0) g.moveTo(X(p.x), Y(p.y)); else g.lineTo(X(p.x), Y(p.y)); });
    g.stroke();
    for (const p of list) {
      g.beginPath();
      g.moveTo(X(p.x), Y(p.y - p.e)); g.lineTo(X(p.x), Y(p.y + p.e));
      g.moveTo(X(p.x) - 4, Y(p.y - p.e)); g.lineTo(X(p.x) + 4, Y(p.y - p.e));
      g.moveTo(X(p.x) - 4, Y(p.y + p.e)); g.lineTo(X(p.x) + 4, Y(p.y + p.e));
      g.stroke();
      g.beginPath(); g.arc(X(p.x), Y(p.y), 3, 0, 2 * Math.PI); g.fill();
    }
    let label = key;
    if (loglog && list.length >= 2) {
      // Least squares on the logs: the exponent and its standard error.
      const lx = list.map(p => Math.log(p.x)), ly = list.map(p => Math.log(p.y)), n = lx.length;
      const mx = lx.reduce((a, b) => a + b) / n, my = ly.reduce((a, b) => a + b) / n;
      let sxx = 0, sxy = 0;
      for (let k = 0; k < n; k++) { sxx += (lx[k] - mx) ** 2; sxy += (lx[k] - mx) * (ly[k] - my); }
      const b = sxy / sxx;
      let rss = 0;
      for (let k = 0; k < n; k++) rss += (ly[k] - my - b * (lx[k] - mx)) ** 2;
      const se = n > 2 ? Math.sqrt(rss / (n - 2) / sxx) : NaN;
      label = (key ? key + ": " : "") + "exponent " + b.toFixed(3) + (isNaN(se) ? "" : " ± " + se.toFixed(3));
      td.querySelector(".sweep-chart").dataset.exponent = b;
    }
    if (label) g.fillText(label, L + 8, T + 16 + 14 * i);
  });
  cv.dataset.points = pts.length;  // for tests: points drawn
  // The runs, one row each.
  const thead = td.querySelector("table.runs thead"), tbody = td.querySelector("table.runs tbody");
  thead.innerHTML = "<tr><th>run</th>" + s.sweep.axes.map(a => "<th>" + a.field + "</th>").join("") +
    "<th>seed</th><th>status</th><th>" + obs + "</th><th>±</th></tr>";
  tbody.textContent = "";
  for (const r of s.runs) {
    const tr = document.createElement("tr");
    const v = r.observables[obs] || {};
    const cells = [r.index, ...s.sweep.axes.map(a => fmt(r.axes[a.field])), r.seed, r.status, fmt(v.value), fmt(v.error)];
    cells.forEach((t, k) => {
      const c = document.createElement("td");
      if (k === 0 && r.job) {
        const l = document.createElement("a");
        l.href = withToken("/jobs/" + r.job + "?f=html");
        l.textContent = t;
        c.appendChild(l);
      } else c.textContent = t === undefined || t === null ? "" : t;
      if (k === 3 + s.sweep.axes.length - 1) c.className = "status status-" + r.status;
      tr.appendChild(c);
    });
    tbody.appendChild(tr);
  }
}

function addSample(job, m) {
  job.series.push({ t: m.time, front: m.front_position, rough: m.roughness });
  job.info.metrics = m;
}

function openStream(job) {
  if (job.source || job.loaded || job.info.processID === "sweep") return;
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
  // A sweep's runs are not rows of their own: the sweep's row expands to them.
  const r = await api("GET", "/jobs?limit=50&sweep=none");
  const summary = document.getElementById("summary");
  if (!r.ok) { summary.textContent = "GET /jobs: " + r.status + " " + ((r.data && r.data.detail) || ""); return; }
  const tbody = document.querySelector("#jobs tbody");
  const counts = {};
  r.data.jobs.forEach((info, i) => {
    counts[info.status] = (counts[info.status] || 0) + 1;
    let job = jobs.get(info.jobID);
    if (!job) {
      job = { info, series: [], source: null, loaded: false, row: makeRow(info.jobID), open: info.jobID === OPEN };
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
    const rows = [...tbody.children].filter(tr => !tr.classList.contains("sweep-detail"));
    if (rows[i] !== job.row) tbody.insertBefore(job.row, rows[i] || null);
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
