// capturelab class board: every private world as a small live picture with its pilot, status,
// time and return; click a world to spotlight it on the class world's view; send a start, a spin,
// a policy or a lab condition to every world; collect every world's last episode as CSV, or show
// it as a table and plots (collect.js).
// The instructor opens /class?token=... (the token is kept for this tab, as on the landing page).
"use strict";

const BOARD_TOKEN_KEY = "capturelab-token";
const ROWS_PERIOD_MS = 1000;
const PICTURE_PERIOD_MS = 500; // two pictures per second per world

function boardToken() {
  const url = new URL(window.location.href);
  const fromUrl = url.searchParams.get("token");
  if (fromUrl) {
    sessionStorage.setItem(BOARD_TOKEN_KEY, fromUrl);
    url.searchParams.delete("token");
    window.history.replaceState(null, "", url.pathname);
  }
  return sessionStorage.getItem(BOARD_TOKEN_KEY);
}

const board = { token: boardToken(), spotlight: null, cards: new Map() };

function call(path, options = {}) {
  const headers = { "Content-Type": "application/json" };
  if (board.token) headers.Authorization = `Bearer ${board.token}`;
  return fetch(path, { ...options, headers });
}

function num(x, digits, unit) {
  return typeof x === "number" && isFinite(x) ? `${x.toFixed(digits)} ${unit}` : "–";
}

function card(world) {
  let el = board.cards.get(world.id);
  if (!el) {
    el = document.createElement("article");
    el.className = "world";
    el.innerHTML = "<img alt=''><div class='name'></div><div class='facts'></div>";
    el.onclick = () => spotlight(board.spotlight === world.id ? null : world.id);
    document.getElementById("grid").append(el);
    board.cards.set(world.id, el);
  }
  return el;
}

function showRows(rows) {
  const seen = new Set();
  for (const world of rows) {
    seen.add(world.id);
    const el = card(world);
    el.classList.toggle("spotlit", board.spotlight === world.id);
    el.querySelector(".name").textContent = `${world.number}. ${world.pilot}`;
    el.querySelector(".facts").textContent =
      `${String(world.status).replace("_", " ")}${world.paused ? " (paused)" : ""} · ${num(world.time, 1, "s")} · ` +
      `return ${num(world.episode_return, 1, "")} · ${world.policy} · ${world.lab_condition}` +
      (world.outcome ? ` · ${world.outcome}` : "");
  }
  for (const [id, el] of board.cards) {
    if (!seen.has(id)) {
      el.remove();
      board.cards.delete(id);
    }
  }
}

async function refreshRows() {
  const reply = await call("/api/class/board");
  const status = document.getElementById("board-status");
  if (!reply.ok) {
    status.textContent = reply.status === 401 || reply.status === 403 ? "the instructor's token is needed" : "no reply";
    status.className = "badge watch";
    return;
  }
  const data = await reply.json();
  board.spotlight = data.spotlight;
  status.textContent = `${data.worlds.length} worlds${data.spotlight ? " · one spotlit" : ""}`;
  status.className = "badge control";
  showRows(data.worlds);
}

async function refreshPictures() {
  for (const [id, el] of board.cards) {
    const reply = await call(`/api/class/picture/${id}`);
    if (!reply.ok) continue;
    const img = el.querySelector("img");
    const old = img.src;
    img.src = URL.createObjectURL(await reply.blob());
    if (old.startsWith("blob:")) URL.revokeObjectURL(old);
  }
}

async function spotlight(id) {
  await call("/api/class/spotlight", { method: "POST", body: JSON.stringify({ world: id }) });
  refreshRows();
}

async function sendToAll() {
  const body = {};
  const start = document.getElementById("send-start").value;
  const spin = document.getElementById("send-spin").value;
  const policy = document.getElementById("send-policy").value;
  const lab = document.getElementById("send-lab").value;
  if (start) body.start = start;
  if (spin !== "") body.spin_deg_per_s = Number(spin);
  if (policy) body.policy = policy;
  if (lab) body.lab_condition = lab;
  const reply = await call("/api/class/send", { method: "POST", body: JSON.stringify(body) });
  const data = await reply.json();
  document.getElementById("send-note").textContent = reply.ok
    ? `sent to ${data.worlds} worlds` + (data.refused.length ? `; ${data.refused.length} refused: ${data.refused[0].reason}` : "")
    : data.detail;
}

async function collectCsv() {
  const reply = await call("/api/class/collect.csv");
  const link = document.createElement("a");
  link.href = URL.createObjectURL(await reply.blob());
  link.download = "class-results.csv";
  link.click();
}

function options(id, names) {
  const select = document.getElementById(id);
  for (const name of names) select.append(new Option(name, name));
}

async function boardMain() {
  const [policies, realism] = await Promise.all([(await fetch("/api/policies")).json(), (await fetch("/api/realism")).json()]);
  options("send-policy", policies.available);
  options("send-lab", Object.keys(realism.bundles));
  document.getElementById("send-button").onclick = sendToAll;
  document.getElementById("release").onclick = () => spotlight(null);
  document.getElementById("collect").onclick = collectCsv;
  document.getElementById("results-button").onclick = window.capturelabResults.show;
  const first = await call("/api/class/board");
  if (first.ok) options("send-start", (await first.json()).starts);
  await refreshRows();
  window.setInterval(refreshRows, ROWS_PERIOD_MS);
  const pictures = async () => {
    await refreshPictures();
    window.setTimeout(pictures, PICTURE_PERIOD_MS);
  };
  pictures();
}

boardMain();
