// Export button: GET /api/v1/export with the bearer header (a plain link cannot send it),
// then save the response under the name from Content-Disposition.
import { api } from "./api.js";

export function initExport({ flash }) {
  const form = document.getElementById("export-form");
  const status = document.getElementById("export-status");
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const q = new URLSearchParams({ format: document.getElementById("export-format").value });
    const obj = document.getElementById("export-object").value.trim();
    if (obj) q.append("object", obj);
    if (document.getElementById("export-success").checked) q.set("success_only", "true");
    const button = document.getElementById("export-button");
    button.disabled = true;
    status.textContent = "exporting…";
    try {
      const r = await api(`/export?${q}`, { raw: true });
      const cd = r.headers.get("Content-Disposition") || "";
      const name = (cd.match(/filename="?([^";]+)"?/) || [])[1] || `softgrasp-export.${q.get("format")}`;
      const url = URL.createObjectURL(await r.blob());
      const a = Object.assign(document.createElement("a"), { href: url, download: name });
      document.body.appendChild(a);
      a.click();
      a.remove();
      setTimeout(() => URL.revokeObjectURL(url), 10000);
      status.textContent = `saved ${name}`;
    } catch (e) {
      status.textContent = "";
      flash(e.detail || String(e), true);
    } finally {
      button.disabled = false;
    }
  });
}
