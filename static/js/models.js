// Models tab: versions with held-out metrics beside the baselines, Activate / Roll back.
import { api, el, fmtTime } from "./api.js";

const METHOD_LABEL = { cfm: "CFM (this model)", identity: "identity (rigid pose)", mean_offset: "mean offset",
  delta: "Δ regressor", cfm_shuffled: "CFM, shuffled conditions", active: "active model" };

function num(v, d = 2) { return v === null || v === undefined || !isFinite(v) ? "–" : Number(v).toFixed(d); }

function splitTable(name, split) {
  const cols = ["pos_mm", "rot_deg"];
  const rows = Object.entries(split.methods || {});
  const best = {};
  for (const c of cols) best[c] = Math.min(...rows.map(([, m]) => (m[c] ?? Infinity)));
  return el("table", { class: "metrics" },
    el("caption", {}, `${name} (n = ${split.n ?? "?"}${split.objects ? `; ${split.objects.join(", ")}` : ""})`),
    el("thead", {}, el("tr", {}, el("th", {}, "method"), el("th", {}, "position error [mm]"), el("th", {}, "rotation error [°]"))),
    el("tbody", {}, ...rows.map(([k, m]) => el("tr", { class: k === "cfm" ? "ours" : "" },
      el("td", {}, METHOD_LABEL[k] || k),
      ...cols.map((c) => el("td", { class: m[c] === best[c] ? "best" : "" }, num(m[c])))))));
}

function modelCard(m, { isAdmin, flash, refresh }) {
  const head = el("div", { class: "model-head" },
    el("strong", {}, `#${m.id} ${m.kind}`), " ",
    m.active ? el("span", { class: "badge active" }, "active") : "",
    el("span", { class: "muted" }, ` created ${fmtTime(m.created_at)}`),
    m.job_id ? el("span", { class: "muted" }, ` · job ${m.job_id}`) : "",
    m.parent_ae_id ? el("span", { class: "muted" }, ` · AE #${m.parent_ae_id}`) : "",
    m.config && m.config.rot_mode ? el("span", { class: "muted" }, ` · ${m.config.rot_mode}`) : "",
    m.kind === "cfm" && !m.active ? el("button", { class: "admin-only small", "data-activate": m.id, disabled: !isAdmin(),
      onclick: async () => {
        try { await api(`/models/${m.id}/activate`, { method: "POST" }); flash(`Model ${m.id} is now active.`); await refresh(); }
        catch (e) { flash(e.detail || String(e), true); }
      } }, "Activate") : "");
  const body = el("div", { class: "model-body" });
  const mt = m.metrics || {};
  if (mt.heldout) {
    for (const [name, split] of Object.entries(mt.heldout)) if (split && split.methods) body.append(splitTable(`held-out ${name}`, split));
  }
  const facts = [];
  for (const k of ["score", "n_pairs", "n_train", "n_val", "n_test", "val_rmse_mm", "val_rmse_shuffled_mm", "time_s"])
    if (mt[k] !== undefined && mt[k] !== null) facts.push(`${k} ${Number.isInteger(mt[k]) ? mt[k] : typeof mt[k] === "number" ? num(mt[k], 3) : mt[k]}`);
  if (mt.activation) facts.push(mt.activation);
  if (facts.length) body.append(el("p", { class: "muted" }, facts.join(" · ")));
  return el("div", { class: `model ${m.active ? "is-active" : ""}`, "data-model": m.id, "data-kind": m.kind }, head, body);
}

export async function renderModels(opts) {
  const models = await api("/models?limit=50");
  const list = document.getElementById("models-list");
  const cfm = models.filter((m) => m.kind === "cfm");
  const ae = models.filter((m) => m.kind === "autoencoder");
  list.replaceChildren(
    ...(cfm.length ? cfm.map((m) => modelCard(m, opts)) : [el("p", { class: "muted" }, "no CFM model yet — press Retrain")]),
    ...(ae.length ? [el("h4", {}, "Autoencoders"), ...ae.map((m) => modelCard(m, opts))] : []));
  const rb = document.getElementById("rollback");
  rb.disabled = !opts.isAdmin();
  rb.onclick = async () => {
    try { const m = await api("/models/rollback", { method: "POST" }); opts.flash(`Rolled back: model ${m.id} is active.`); await opts.refresh(); }
    catch (e) { opts.flash(e.detail || String(e), true); }
  };
  return models;
}
