// Training tab: Retrain form, queue, live progress over SSE with loss curves and ETA.
import { api, el, fmtEta, fmtTime, plotly, sse, PLOT_CONFIG, PLOT_LAYOUT } from "./api.js";

let stream = null;       // AbortController of the SSE stream
let streamJob = null;    // job id followed
let history = [];        // loss history of the followed job
const STAGE_COLORS = { autoencoder: "#8e5bd8", cfm: "#3b7dd8", delta: "#e08a2c", sleep: "#4aa564" };

export function initTraining({ flash, isAdmin, refresh }) {
  document.getElementById("retrain-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    if (!isAdmin()) { flash("Retrain needs the admin role.", true); return; }
    const config = {
      epochs: Number(document.getElementById("opt-epochs").value),
      ae_epochs: Number(document.getElementById("opt-ae-epochs").value),
      patience: Number(document.getElementById("opt-patience").value),
      rot_mode: document.getElementById("opt-rot-mode").value,
      retrain_ae: document.getElementById("opt-retrain-ae").checked,
    };
    try {
      const job = await api("/jobs", { method: "POST", body: { kind: "retrain", config } });
      flash(job.queue_position ? `Job ${job.id} queued (position ${job.queue_position + 1}).` : `Job ${job.id} queued.`);
      await refresh();
    } catch (e) { flash(e.detail || String(e), true); }
  });
}

async function drawLoss() {
  const P = await plotly();
  // one-shot stages (encode, evaluate) have a single point: nothing to draw as a curve
  const stages = [...new Set(history.map((p) => p.stage))].filter((s) => history.filter((p) => p.stage === s).length > 1);
  const traces = [];
  for (const s of stages) {
    const pts = history.filter((p) => p.stage === s);
    const color = STAGE_COLORS[s] || "#555";
    traces.push({ x: pts.map((p) => p.epoch), y: pts.map((p) => p.train_loss), name: `${s} train`, mode: "lines", line: { color } });
    if (pts.some((p) => p.val_loss !== undefined))
      traces.push({ x: pts.map((p) => p.epoch), y: pts.map((p) => p.val_loss ?? null), name: `${s} val`, mode: "lines", line: { color, dash: "dot" } });
  }
  await P.react("chart-loss", traces, { ...PLOT_LAYOUT, title: { text: "Loss", font: { size: 14 } },
    xaxis: { title: "epoch" }, yaxis: { title: "loss", type: "log" }, legend: { orientation: "h" } }, PLOT_CONFIG);
}

function showLive(job) {
  const p = job.progress || {};
  const frac = p.epochs ? Math.min(1, (p.epoch || 0) / p.epochs) : (job.state === "succeeded" ? 1 : 0);
  document.getElementById("live-job").textContent = `job ${job.id} · ${job.state}`;
  const parts = [p.stage ? `stage ${p.stage}` : "", p.epochs ? `epoch ${p.epoch}/${p.epochs}` : "",
    p.train_loss !== undefined && p.train_loss !== null ? `train ${Number(p.train_loss).toExponential(3)}` : "",
    p.val_loss !== undefined && p.val_loss !== null ? `val ${Number(p.val_loss).toExponential(3)}` : "",
    job.state === "running" && p.eta_s !== undefined ? `ETA ${fmtEta(p.eta_s)}` : "", job.message];
  const status = document.getElementById("live-status");
  status.textContent = parts.filter(Boolean).join(" · ");
  status.dataset.state = job.state;
  status.dataset.epoch = p.epoch ?? "";
  document.getElementById("live-bar").style.width = `${(100 * frac).toFixed(1)}%`;
}

function follow(job, onEnd) {
  if (streamJob === job.id) return;
  if (stream) stream.abort();
  streamJob = job.id;
  history = [];
  stream = sse(`/jobs/${job.id}/events`, (name, data) => {
    if (name === "progress") {
      history = data.history_reset ? data.history : history.concat(data.history);
      showLive(data.job);
      drawLoss();
    } else if (name === "end") {
      onEnd();
    }
  }, () => { if (streamJob === job.id) stream = null; });
}

export async function renderTraining({ flash, isAdmin, refresh }) {
  const jobs = await api("/jobs?limit=30");
  const tbody = document.querySelector("#jobs-table tbody");
  tbody.replaceChildren(...jobs.map((j) => {
    const p = j.progress || {};
    const cancel = ["queued", "running"].includes(j.state)
      ? el("button", { class: "admin-only small", onclick: async () => {
        try { await api(`/jobs/${j.id}/cancel`, { method: "POST" }); flash(`Cancel requested for job ${j.id}.`); await refresh(); }
        catch (e) { flash(e.detail || String(e), true); }
      } }, "Cancel") : "";
    return el("tr", { "data-job": j.id, "data-state": j.state },
      el("td", {}, j.id), el("td", {}, el("span", { class: `badge ${j.state}` }, j.state)),
      el("td", {}, p.stage || ""), el("td", {}, p.epochs ? `${p.epoch ?? 0}/${p.epochs}` : ""),
      el("td", {}, j.state === "running" ? fmtEta(p.eta_s) : ""), el("td", { class: "msg" }, j.message),
      el("td", {}, j.result_model_id ?? ""), el("td", {}, fmtTime(j.created_at)), el("td", {}, cancel));
  }));
  if (!jobs.length) tbody.append(el("tr", {}, el("td", { colspan: 9, class: "muted" }, "no jobs yet")));
  for (const b of document.querySelectorAll(".admin-only")) b.disabled = !isAdmin();
  const live = jobs.find((j) => j.state === "running") || jobs.find((j) => j.state === "queued") || jobs[0];
  if (live) follow(live, refresh);
  return jobs;
}
