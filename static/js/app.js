// Dashboard entry: login with the operator token, tabs, periodic refresh.
import { api, getToken, setToken } from "./api.js";
import { renderDataset } from "./dataset.js";
import { renderEvaluation } from "./evaluation.js";
import { renderModels } from "./models.js";
import { initExport } from "./export.js";
import { initTraining, renderTraining } from "./training.js";

let me = null;
let tab = "dataset";
let timer = null;
const RENDER = { dataset: renderDataset, training: () => renderTraining(opts), models: () => renderModels(opts), evaluation: renderEvaluation };

function flash(msg, isError = false) {
  const f = document.getElementById("flash");
  f.textContent = msg;
  f.className = isError ? "flash error" : "flash";
  f.hidden = false;
  clearTimeout(flash.t);
  flash.t = setTimeout(() => { f.hidden = true; }, isError ? 10000 : 5000);
}

const isAdmin = () => !!me && me.role === "admin";

async function refresh() {
  try {
    await RENDER[tab]();
    document.body.dataset.ready = tab;
  } catch (e) {
    if (e.status === 401) return logout("Your token is no longer valid; log in again.");
    flash(e.detail || String(e), true);
  }
}
const opts = { flash, isAdmin, refresh };

function showTab(name) {
  tab = name;
  for (const b of document.querySelectorAll("#tabs button")) b.classList.toggle("active", b.dataset.tab === name);
  for (const s of document.querySelectorAll(".tab")) s.hidden = s.id !== `tab-${name}`;
  location.hash = name;
  refresh();
}

function logout(message) {
  setToken("");
  me = null;
  clearInterval(timer);
  document.getElementById("main").hidden = true;
  document.getElementById("tabs").hidden = true;
  document.getElementById("logout").hidden = true;
  document.getElementById("operator-link").hidden = true;
  document.getElementById("whoami").textContent = "";
  document.getElementById("login").hidden = false;
  document.getElementById("login-error").textContent = message || "";
}

async function login() {
  try {
    me = await api("/operators/me");
  } catch (e) {
    return logout(e.status === 401 ? "Unknown or disabled token." : (e.detail || String(e)));
  }
  document.getElementById("login").hidden = true;
  document.getElementById("main").hidden = false;
  document.getElementById("tabs").hidden = false;
  document.getElementById("logout").hidden = false;
  document.getElementById("whoami").textContent = `${me.name} (${me.role})`;
  document.body.classList.toggle("is-admin", isAdmin());
  fetch("/api/v1/health").then((r) => r.json()).then((h) => {  // not awaited: in parallel
    if (h.viser_port) {
      const a = document.getElementById("operator-link");
      a.href = `${location.protocol}//${location.hostname}:${h.viser_port}/`;
      a.hidden = false;
    }
  }).catch(() => { /* health is optional */ });
  const wanted = location.hash.slice(1);
  showTab(RENDER[wanted] ? wanted : "dataset");
  clearInterval(timer);
  timer = setInterval(() => { if (!document.hidden) refresh(); }, 5000);
}

document.getElementById("login-form").addEventListener("submit", (ev) => {
  ev.preventDefault();
  setToken(document.getElementById("token").value.trim());
  login();
});
document.getElementById("logout").addEventListener("click", () => logout());
for (const b of document.querySelectorAll("#tabs button")) b.addEventListener("click", () => showTab(b.dataset.tab));
initTraining(opts);
initExport(opts);
// A login link (`softgrasp demo` prints one) carries ?token=...: keep it, then drop it
// from the address bar so it is not left in the history or shared by copy-paste.
const linkToken = new URLSearchParams(location.search).get("token");
if (linkToken) {
  setToken(linkToken);
  history.replaceState(null, "", location.pathname + location.hash);
}
if (getToken()) login();
