// The job page (/jobs/{id} in a browser): the colony at any snapshot (server-drawn pictures,
// GET /jobs/{id}/frames/{n}.png) with a time slider, and charts of every observable against
// time (GET /jobs/{id}/observables), updating while the job runs. Plain JS, no build step.
"use strict";

// (token, withToken, api, fmt, FINAL: common.js)
const jobId = location.pathname.split("/").filter(Boolean)[1];
const POLL_MS = 1500;
const CHARTS = [
  ["front_position", "front (µm)"], ["roughness", "roughness (µm²)"], ["speed", "speed (µm/h)"],
  ["cells", "cells"], ["frozen_cells", "frozen cells"], ["max_overlap", "max overlap (h/d)"],
  ["mean_overlap", "mean overlap (h/d)"], ["dt", "dt (h)"], ["biomass", "biomass (µm²)"],
  ["width", "width (µm)"], ["packing_fraction", "packing fraction"], ["active_layer_width", "active layer (µm)"],
];

const state = { status: "", frames: [], shown: -1, series: { time: [] }, last: 0, final: false };

const $ = (id) => document.getElementById(id);

function setupCharts() {
  for (const [key, label] of CHARTS) {
    const fig = document.createElement("figure");
    fig.className = "obs";
    fig.dataset.key = key;
    const cap = document.createElement("figcaption");
    cap.textContent = label;
    const c = document.createElement("canvas");
    c.width = 320;
    c.height = 130;
    fig.append(cap, c);
    $("charts").appendChild(fig);
  }
}

function drawChart(fig) {
  const key = fig.dataset.key;
  const t = state.series.time || [], y = state.series[key] || [];
  const c = fig.querySelector("canvas"), g = c.getContext("2d");
  g.clearRect(0, 0, c.width, c.height);
  fig.dataset.samples = String(y.length);
  const L = 48, R = 6, T = 6, B = 18, w = c.width - L - R, h = c.height - T - B;
  g.strokeStyle = "#bbb";
  g.strokeRect(L, T, w, h);
  if (y.length < 1) return;
  let t0 = t[0], t1 = t[t.length - 1], lo = Infinity, hi = -Infinity;
  for (const v of y) if (isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  if (!(hi > lo)) { hi = lo + 1; lo -= 1e-12; }
  if (!(t1 > t0)) t1 = t0 + 1;
  g.fillStyle = "#444";
  g.font = "10px sans-serif";
  g.textAlign = "right";
  g.fillText(fmt(hi, 3), L - 3, T + 8);
  g.fillText(fmt(lo, 3), L - 3, T + h);
  g.textAlign = "left";
  g.fillText(fmt(t0, 3) + " h", L, c.height - 4);
  g.textAlign = "right";
  g.fillText(fmt(t1, 3) + " h", L + w, c.height - 4);
  g.strokeStyle = "#1f77b4";
  g.lineWidth = 1.4;
  g.beginPath();
  let pen = false;
  for (let i = 0; i < y.length; ++i) {
    if (!isFinite(y[i])) { pen = false; continue; }
    const px = L + (t[i] - t0) / (t1 - t0) * w, py = T + h - (y[i] - lo) / (hi - lo) * h;
    if (pen) g.lineTo(px, py); else g.moveTo(px, py);
    pen = true;
  }
  g.stroke();
  // The latest frame's time on every chart.
  if (state.shown >= 0 && state.frames[state.shown]) {
    const tf = state.frames[state.shown].time, px = L + (tf - t0) / (t1 - t0) * w;
    g.strokeStyle = "#e0701a";
    g.beginPath();
    g.moveTo(px, T);
    g.lineTo(px, T + h);
    g.stroke();
  }
}

function drawCharts() { for (const fig of document.querySelectorAll("figure.obs")) drawChart(fig); }

function frameUrl(k) {
  const q = new URLSearchParams({ color: $("color").value, field: $("field").checked ? "true" : "false" });
  return withToken("/jobs/" + jobId + "/frames/" + k + ".png?" + q.toString());
}

function showFrame(k) {
  if (k < 0 || k >= state.frames.length) return;
  state.shown = k;
  const f = state.frames[k];
  const img = $("frame");
  img.dataset.frame = String(k);
  img.src = frameUrl(k) + "&v=" + (state.final ? "final" : state.frames.length);
  $("frame-label").textContent = "snapshot " + k + " of " + (state.frames.length - 1) + " · t = " + fmt(f.time, 4) + " h";
  $("slider").value = String(k);
  drawCharts();
}

async function pollStatus() {
  const r = await api("GET", "/jobs/" + jobId);
  if (!r.ok) { $("job-line").textContent = (r.data && r.data.detail) || ("HTTP " + r.status); return; }
  const s = r.data;
  // Another attempt (the daemon stopped, the job resumed): its samples are renumbered from the
  // rebuilt result, so the charts start over from the first.
  if (state.attempts !== undefined && s.attempts !== state.attempts) {
    state.series = { time: [] };
    state.last = 0;
  }
  state.attempts = s.attempts;
  state.status = s.status;
  document.body.dataset.status = s.status;
  $("job-line").textContent = s.processID + " · created " + (s.created || "") + (s.finished ? " · finished " + s.finished : "");
  $("job-status").textContent = s.status;
  $("job-status").className = "status status-" + s.status;
  $("job-progress").value = s.progress || 0;
  $("job-percent").textContent = (s.progress || 0) + "%";
  $("job-message").textContent = s.message || "";
  $("job-resume").textContent = resumeNote(s);
  const links = $("job-links");
  links.textContent = "";
  if (FINAL.has(s.status)) {
    for (const [name, label] of [["result.h5", "result (HDF5)"], ["result.xmf", "ParaView (XDMF)"]]) {
      const a = document.createElement("a");
      a.href = withToken("/jobs/" + jobId + "/results/" + name);
      a.className = "result-link";
      a.textContent = label;
      links.append(" ", a);
    }
  }
}

async function pollObservables() {
  for (;;) {
    const r = await api("GET", "/jobs/" + jobId + "/observables?after=" + state.last);
    if (!r.ok) return;
    for (const [k, v] of Object.entries(r.data.columns)) (state.series[k] = state.series[k] || []).push(...v);
    state.last = r.data.last;
    if (!r.data.more) break;
  }
  drawCharts();
}

async function pollFrames() {
  const r = await api("GET", "/jobs/" + jobId + "/frames");
  if (!r.ok) return;
  const n = r.data.frames.length, grew = n !== state.frames.length;
  state.frames = r.data.frames;
  $("slider").max = String(Math.max(0, n - 1));
  document.body.dataset.frames = String(n);
  if (n > 0 && (state.shown < 0 || ($("follow").checked && (grew || FINAL.has(state.status))))) showFrame(n - 1);
}

async function tick() {
  try {
    await pollStatus();
    const final = FINAL.has(state.status);
    await pollObservables();
    await pollFrames();
    if (final) {
      state.final = true;
      if (state.shown >= 0) showFrame(state.shown);
      document.body.dataset.settled = "true";
      return;  // a finished job does not change
    }
  } catch (e) {
    $("job-line").textContent = "cannot reach colonyd: " + e;
  }
  setTimeout(tick, POLL_MS);
}

function init() {
  $("job-id").textContent = jobId;
  document.title = "colonyd: job " + jobId.slice(0, 8);
  for (const c of ["growth", "nutrient", "orientation", "frozen", "lineage"]) {
    const o = document.createElement("option");
    o.value = o.textContent = c;
    $("color").appendChild(o);
  }
  $("slider").addEventListener("input", () => { $("follow").checked = false; showFrame(Number($("slider").value)); });
  $("color").addEventListener("change", () => showFrame(state.shown));
  $("field").addEventListener("change", () => showFrame(state.shown));
  // A picture the server could not draw right now (503: busy, or the file between two states):
  // asked for again in a moment.
  let retries = 0;
  $("frame").addEventListener("error", () => {
    if (state.shown >= 0 && ++retries <= 30) setTimeout(() => showFrame(state.shown), 1000);
  });
  $("frame").addEventListener("load", () => {
    const img = $("frame");
    img.dataset.loaded = img.dataset.frame;
    img.dataset.loadedWidth = String(img.naturalWidth);
  });
  setupCharts();
  tick();
}

init();
