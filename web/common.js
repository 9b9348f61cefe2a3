// What both pages share: the access token, API calls with it, number formatting.
"use strict";

const params = new URLSearchParams(location.search);
// With colonyd --token, open a page once with ?access_token=TOKEN: the server sets a cookie
// that its assets and event streams carry; API calls send the token as a bearer header too.
const token = params.get("access_token") || "";
const FINAL = new Set(["successful", "failed", "dismissed"]);

function withToken(url) {
  if (!token) return url;
  return url + (url.includes("?") ? "&" : "?") + "access_token=" + encodeURIComponent(token);
}

async function api(method, url, body) {
  const headers = { "Accept": "application/json" };
  if (token) headers["Authorization"] = "Bearer " + token;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const res = await fetch(url, { method, headers, body });
  const text = await res.text();
  let data = null;
  try { data = text ? JSON.parse(text) : null; } catch (e) { data = { detail: text }; }
  return { ok: res.ok, status: res.status, data };
}

function fmt(x, digits = 3) {
  if (x === undefined || x === null || !isFinite(x)) return "";
  if (x !== 0 && (Math.abs(x) >= 1e5 || Math.abs(x) < 1e-3)) return x.toExponential(2);
  return Number(x.toPrecision(digits)).toString();
}

// "attempt 2 · checkpoint 20:41:07 UTC (t = 0.83 h)": how a job has survived stops, or "" for a
// job that ran once and took no checkpoint worth showing.
function resumeNote(info) {
  const parts = [];
  if ((info.attempts || 0) > 1) parts.push("attempt " + info.attempts);
  const c = info.checkpoint;
  if (c && !FINAL.has(info.status)) parts.push("checkpoint " + String(c.taken).slice(11, 19) + " UTC (t = " + fmt(c.time) + " h)");
  if (info.continues) parts.push("continues " + info.continues.slice(0, 8));
  return parts.join(" · ");
}
