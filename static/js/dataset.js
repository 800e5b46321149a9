// Dataset tab: pairs per object / category / operator, recent pairs, captures without pairs.
import { api, el, fmtTime, imageUrl, plotly, PLOT_CONFIG, PLOT_LAYOUT } from "./api.js";

function bar(P, id, title, labels, values, color) {
  return P.react(id, [{ type: "bar", x: labels, y: values, marker: { color }, text: values.map(String), textposition: "auto" }],
    { ...PLOT_LAYOUT, title: { text: title, font: { size: 14 } }, yaxis: { title: "pairs" } }, PLOT_CONFIG);
}

function thumb(capture, caption) {
  const img = el("img", { alt: `depth of capture ${capture}`, width: 128, loading: "lazy" });
  imageUrl(`/captures/${capture}/thumbnail.png?size=128`).then((u) => { img.src = u; }).catch(() => { img.alt = "missing"; });
  return el("figure", { class: "thumb" }, img, el("figcaption", {}, caption));
}

// Few bars (categories, operators): plain HTML bars, cheaper than a plotly chart.
function htmlBars(id, title, labels, values, color) {
  const max = Math.max(1, ...values);
  const box = document.getElementById(id);
  box.replaceChildren(el("h4", {}, title), ...labels.map((l, i) => el("div", { class: "hbar", title: `${l}: ${values[i]}` },
    el("span", { class: "hbar-label" }, l),
    el("span", { class: "hbar-track" }, el("span", { class: "hbar-fill", style: `width:${(100 * values[i]) / max}%;background:${color}` })),
    el("span", { class: "hbar-value" }, values[i]))));
  if (!labels.length) box.append(el("p", { class: "muted" }, "no pairs yet"));
}

export async function renderDataset() {
  const st = await api("/stats/pairs?recent=12");
  document.getElementById("n-pairs").textContent = st.total_pairs;
  document.getElementById("n-captures").textContent = st.captures_total;
  document.getElementById("n-empty").textContent = st.captures_without_pairs;
  document.getElementById("n-deleted").textContent = st.deleted_pairs;
  // thumbnails first: their requests run while the chart is drawn
  const recent = document.getElementById("recent-pairs");
  recent.replaceChildren(...st.recent_pairs.map((p) =>
    thumb(p.capture_id, `#${p.id} ${p.object} · ${p.operator} · ${fmtTime(p.created_at)}`)));
  if (!st.recent_pairs.length) recent.append(el("p", { class: "muted" }, "no pairs yet — collect some in the operator station"));
  const empty = document.getElementById("empty-captures");
  empty.replaceChildren(...st.recent_captures_without_pairs.map((c) =>
    thumb(c.id, `capture ${c.id} ${c.object} · ${fmtTime(c.created_at)}`)));
  if (!st.recent_captures_without_pairs.length) empty.append(el("p", { class: "muted" }, "every capture has pairs"));
  htmlBars("chart-by-category", "Pairs per category", st.by_category.map((r) => r.category), st.by_category.map((r) => r.pairs), "#e08a2c");
  htmlBars("chart-by-operator", "Pairs per operator", st.by_operator.map((r) => r.operator), st.by_operator.map((r) => r.pairs), "#4aa564");
  const P = await plotly();
  await bar(P, "chart-by-object", "Pairs per object", st.by_object.map((r) => r.object), st.by_object.map((r) => r.pairs), "#3b7dd8");
  return st;
}
