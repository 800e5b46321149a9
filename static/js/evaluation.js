// Evaluation tab: success rates by pose source × category × seen/unseen (the paper's
// Fig. 4), with counts and 95 % Wilson intervals; blind and non-blind trials apart.
import { api, el, plotly, PLOT_CONFIG, PLOT_LAYOUT } from "./api.js";

const SOURCE_COLOR = { rigid: "#9aa3ad", cfm: "#3b7dd8", manual: "#e08a2c" };
const CAT_ORDER = ["overall", "cylindrical", "rectangular", "spherical", "flat", "other"];

async function chart(P, id, groups, title) {
  const fin = groups.filter((g) => g.gripper === "finray");
  const sources = [...new Set(fin.map((g) => g.pose_source))].sort();
  const cats = CAT_ORDER.filter((c) => fin.some((g) => g.category === c));
  const traces = [];
  for (const [si, seen] of [[0, true], [1, false]]) {
    for (const s of sources) {
      const rows = cats.map((c) => fin.find((g) => g.pose_source === s && g.category === c && g.seen === seen));
      traces.push({
        type: "bar", name: s, legendgroup: s, showlegend: si === 0, marker: { color: SOURCE_COLOR[s] || "#555" },
        x: cats, y: rows.map((r) => (r ? 100 * r.rate : null)),
        text: rows.map((r) => (r ? `${r.successes}/${r.trials}` : "")), textposition: "outside",
        error_y: { type: "data", symmetric: false, array: rows.map((r) => (r ? 100 * (r.ci_high - r.rate) : 0)),
          arrayminus: rows.map((r) => (r ? 100 * (r.rate - r.ci_low) : 0)), thickness: 1.2, width: 3 },
        xaxis: si === 0 ? "x" : "x2", yaxis: si === 0 ? "y" : "y2",
        hovertemplate: "%{x}: %{y:.0f}% (%{text})<extra>" + s + (seen ? " · seen" : " · unseen") + "</extra>",
      });
    }
  }
  const layout = {
    ...PLOT_LAYOUT, barmode: "group", title: { text: title, font: { size: 14 } },
    grid: { rows: 1, columns: 2, pattern: "independent" },
    yaxis: { title: "success rate [%]", range: [0, 110] }, yaxis2: { range: [0, 110] },
    annotations: [
      { text: "seen objects", xref: "x domain", yref: "y domain", x: 0.5, y: 1.08, showarrow: false },
      { text: "unseen objects", xref: "x2 domain", yref: "y2 domain", x: 0.5, y: 1.08, showarrow: false }],
    legend: { orientation: "h", y: -0.2 },
  };
  if (!fin.length) layout.annotations.push({ text: "no labelled trials yet", xref: "paper", yref: "paper", x: 0.5, y: 0.5, showarrow: false, font: { size: 16 } });
  await P.react(id, traces, layout, PLOT_CONFIG);
}

export async function renderEvaluation() {
  const st = await api("/stats/success");
  document.getElementById("n-pending").textContent = st.pending_trials;
  const P = await plotly();
  await chart(P, "chart-success", st.groups.filter((g) => !g.blind), "Non-blind trials");
  await chart(P, "chart-success-blind", st.groups.filter((g) => g.blind), "Blind trials");
  const tbody = document.querySelector("#success-table tbody");
  tbody.replaceChildren(...st.groups.map((g) => el("tr", {},
    el("td", {}, g.pose_source), el("td", {}, g.gripper), el("td", {}, g.category), el("td", {}, g.seen ? "seen" : "unseen"),
    el("td", {}, g.blind ? "yes" : "no"), el("td", {}, `${g.successes} / ${g.trials}`),
    el("td", {}, g.rate === null ? "–" : `${(100 * g.rate).toFixed(0)} %`),
    el("td", {}, `${(100 * g.ci_low).toFixed(0)}–${(100 * g.ci_high).toFixed(0)} %`))));
  return st;
}
