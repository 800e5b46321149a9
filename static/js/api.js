// REST + SSE helpers. The operator token lives in localStorage and goes out as a bearer
// header; Server-Sent Events are read with fetch() streaming so the header can be sent.
const KEY = "softgrasp.token";
export const API = "/api/v1";

export function getToken() { return localStorage.getItem(KEY) || ""; }
export function setToken(t) { if (t) localStorage.setItem(KEY, t); else localStorage.removeItem(KEY); }

export class ApiError extends Error {
  constructor(status, detail) { super(detail); this.status = status; this.detail = detail; }
}

function detailOf(body, status) {
  if (!body) return `HTTP ${status}`;
  const d = body.detail;
  if (typeof d === "string") return d;
  if (Array.isArray(d)) return d.map((e) => `${(e.loc || []).slice(1).join(".")}: ${e.msg}`).join("; ");
  return JSON.stringify(body);
}

export async function api(path, { method = "GET", body, raw = false } = {}) {
  const headers = { Authorization: `Bearer ${getToken()}` };
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const r = await fetch(API + path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  if (!r.ok) {
    let parsed = null;
    try { parsed = await r.json(); } catch { /* not JSON */ }
    throw new ApiError(r.status, detailOf(parsed, r.status));
  }
  return raw ? r : r.json();
}

// Object URL of an authorised image (thumbnails); cached per path.
const imgCache = new Map();
export async function imageUrl(path) {
  if (imgCache.has(path)) return imgCache.get(path);
  const r = await api(path, { raw: true });
  const url = URL.createObjectURL(await r.blob());
  imgCache.set(path, url);
  return url;
}

// Read an SSE stream: onEvent(name, data) per event; returns an AbortController.
export function sse(path, onEvent, onClose) {
  const ctrl = new AbortController();
  (async () => {
    try {
      const r = await fetch(API + path, { headers: { Authorization: `Bearer ${getToken()}` }, signal: ctrl.signal });
      if (!r.ok) throw new ApiError(r.status, `HTTP ${r.status}`);
      const reader = r.body.getReader();
      const dec = new TextDecoder();
      let buf = "";
      for (;;) {
        const { value, done } = await reader.read();
        if (done) break;
        buf += dec.decode(value, { stream: true });
        let i;
        while ((i = buf.indexOf("\n\n")) >= 0) {
          const block = buf.slice(0, i); buf = buf.slice(i + 2);
          let name = "message", data = "";
          for (const line of block.split("\n")) {
            if (line.startsWith("event: ")) name = line.slice(7);
            else if (line.startsWith("data: ")) data += line.slice(6);
          }
          if (data) onEvent(name, JSON.parse(data));
        }
      }
    } catch (e) {
      if (e.name !== "AbortError") console.warn("sse", e);
    } finally {
      if (onClose) onClose();
    }
  })();
  return ctrl;
}

export function fmtTime(iso) {
  if (!iso) return "";
  const d = new Date(iso);
  return d.toLocaleString(undefined, { month: "short", day: "numeric", hour: "2-digit", minute: "2-digit", second: "2-digit" });
}

export function fmtEta(s) {
  if (s === null || s === undefined || !isFinite(s)) return "";
  if (s < 60) return `${Math.round(s)} s`;
  if (s < 3600) return `${Math.floor(s / 60)} min ${Math.round(s % 60)} s`;
  return `${(s / 3600).toFixed(1)} h`;
}

export function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") e.className = v;
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else if (v !== undefined && v !== null && v !== false) e.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children) if (c !== null && c !== undefined) e.append(c instanceof Node ? c : String(c));
  return e;
}

// Plotly is loaded with `defer`; wait for it.
export function plotly() {
  return new Promise((resolve) => {
    if (window.Plotly) return resolve(window.Plotly);
    const t = setInterval(() => { if (window.Plotly) { clearInterval(t); resolve(window.Plotly); } }, 30);
  });
}

export const PLOT_CONFIG = { displaylogo: false, responsive: true, modeBarButtonsToRemove: ["lasso2d", "select2d"] };
export const PLOT_LAYOUT = {
  margin: { l: 50, r: 10, t: 36, b: 60 }, paper_bgcolor: "rgba(0,0,0,0)", plot_bgcolor: "rgba(0,0,0,0)",
  font: { family: "system-ui, sans-serif", size: 12 },
};
