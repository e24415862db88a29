// capturelab landing page: embeds the live viser scene, shows who may steer, streams readouts
// (the replayed instant while the viewer replays an episode), opens the Learn tab when a lesson
// starts, and hides the lesson controls a watching tab cannot press.
// Plain ES2017, no dependencies, nothing fetched from outside this server.
"use strict";

const TOKEN_KEY = "capturelab-token";

function takeToken() {
  // A token in the address bar is kept for this tab only (sessionStorage) and removed from the URL.
  const url = new URL(window.location.href);
  const fromUrl = url.searchParams.get("token");
  if (fromUrl) {
    sessionStorage.setItem(TOKEN_KEY, fromUrl);
    url.searchParams.delete("token");
    window.history.replaceState(null, "", url.pathname + url.search + url.hash);
  }
  return sessionStorage.getItem(TOKEN_KEY);
}

function viewerUrl(viser, token) {
  const base = viser.path
    ? new URL(viser.path, window.location.href)
    : new URL(`${window.location.protocol}//${window.location.hostname}:${viser.port}/`);
  if (!token) return base.href;
  const ws = new URL(base.href);
  ws.protocol = base.protocol === "https:" ? "wss:" : "ws:";
  ws.pathname = ws.pathname.replace(/\/$/, "") || "/"; // the viser client's own choice: no trailing slash
  ws.searchParams.set("token", token);
  return `${base.href}?websocket=${encodeURIComponent(ws.href)}`;
}

async function showAccess(info, token) {
  const badge = document.getElementById("access");
  if (!info.token_required) {
    badge.textContent = "open: every tab may steer";
    badge.className = "badge open";
    return;
  }
  if (!token) {
    badge.textContent = "watching (read-only)";
    badge.className = "badge watch";
    return;
  }
  const reply = await fetch("/api/access", { headers: { Authorization: `Bearer ${token}` } });
  const access = await reply.json();
  badge.textContent = access.control ? "instructor control" : "watching (the token was not accepted)";
  badge.className = access.control ? "badge control" : "badge watch";
}

function fmt(x, digits) {
  return typeof x === "number" && isFinite(x) ? x.toFixed(digits) : "–";
}

function showReadouts(snapshot) {
  document.getElementById("r-time").textContent = `${fmt(snapshot.time, 1)} s`;
  document.getElementById("r-status").textContent = String(snapshot.status || "–").replace("_", " ");
  if (snapshot.policy) document.getElementById("r-policy").textContent = snapshot.policy;
  if (snapshot.episode_id !== undefined) document.getElementById("r-episode").textContent = `#${snapshot.episode_id}`;
}

function showReplay(msg) {
  // The viewer replays a finished episode (the live world is paused): the box shows that instant.
  if (!msg.active) {
    fetch(worldApi("/state")).then((r) => r.json()).then(showReadouts, () => {});
    return;
  }
  document.getElementById("r-time").textContent = `${fmt(msg.time, 1)} s of ${fmt(msg.duration, 1)} s (replay)`;
  document.getElementById("r-status").textContent = `replay: ${String(msg.status).replace("_", " ")}`;
  document.getElementById("r-episode").textContent = `#${msg.episode_id} (replay)`;
}

function worldApi(path) {
  return window.capturelabWorld ? window.capturelabWorld.api(path) : `/api${path}`;
}

function viewerDocument() {
  const frame = document.getElementById("viewer");
  return frame && frame.contentDocument;
}

function openViewerTab(label) {
  // The viewer's panel is served from this origin: its tabs can be chosen from here.
  const doc = viewerDocument();
  const tab = doc && [...doc.querySelectorAll('[role="tab"]')].find((t) => t.textContent.trim() === label);
  if (tab && tab.getAttribute("aria-selected") !== "true") {
    const view = doc.defaultView; // viser's tabs answer the press itself, not a click event
    for (const type of ["pointerdown", "mousedown", "pointerup", "mouseup", "click"]) {
      tab.dispatchEvent(new view.MouseEvent(type, { bubbles: true, cancelable: true, view }));
    }
  }
  return Boolean(tab);
}

let lessonShown = null;

function followLesson(lesson, tries = 30) {
  // A lesson that starts (or runs when the page opens) brings every tab to the Learn tab, once.
  if (lesson && lesson !== lessonShown && !openViewerTab("Learn") && tries > 0) {
    window.setTimeout(() => followLesson(lesson, tries - 1), 1000); // the viewer is still loading
    return;
  }
  lessonShown = lesson;
}

function hideWhatThisTabCannotPress() {
  // A watching tab's panel holds a marker listing the shared lesson buttons and dropdowns it cannot use.
  const doc = viewerDocument();
  const marker = doc && doc.querySelector(".capturelab-watching");
  if (!marker) return;
  const labels = new Set(JSON.parse(marker.dataset.hide || "[]"));
  for (const button of doc.querySelectorAll("button")) {
    if (labels.has(button.textContent.trim()) && button.style.display !== "none") button.style.display = "none";
  }
  const inputs = new Set(JSON.parse(marker.dataset.hideInputs || "[]"));
  for (const row of doc.querySelectorAll(".mantine-Flex-root")) {
    // a control's row: its label's text (an input's value is not text) and its input
    const hit = inputs.has(row.textContent.trim()) && row.querySelector("input");
    if (hit && row.style.display !== "none") row.style.display = "none";
  }
}

function watchViewer() {
  const frame = document.getElementById("viewer");
  frame.addEventListener("load", () => {
    const doc = viewerDocument();
    if (!doc) return;
    new MutationObserver(hideWhatThisTabCannotPress).observe(doc.body, { childList: true, subtree: true });
    hideWhatThisTabCannotPress();
    fetch(worldApi("/lessons/current")).then((r) => r.json()).then((s) => followLesson(s.lesson), () => {});
  });
}

function showModelCard(info) {
  const card = document.getElementById("model-card");
  if (info.model_card) {
    card.href = info.model_card;
    card.textContent = `Model card of the loaded policy (${info.policy})`;
  } else {
    card.removeAttribute("href");
    card.textContent = `The loaded policy (${info.policy}) is a baseline without a model card`;
  }
}

async function fetchInfo() {
  return (await fetch("/api/info")).json();
}

function stream() {
  const proto = window.location.protocol === "https:" ? "wss:" : "ws:";
  const ws = new WebSocket(`${proto}//${window.location.host}${worldApi("/stream")}`);
  ws.onmessage = async (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.type === "snapshot") showReadouts(msg.state);
    else if (msg.type === "step") showReadouts(msg.record);
    else if (msg.type === "reset") showReadouts({ time: 0, status: "approaching", episode_id: msg.episode_id });
    else if (msg.type === "episode_end") showReadouts({ time: msg.episode.duration, status: msg.episode.outcome });
    else if (msg.type === "replay") showReplay(msg);
    else if (msg.type === "lesson") followLesson(msg.lesson);
    else if (msg.type === "settings" && msg.changes.policy) {
      document.getElementById("r-policy").textContent = msg.changes.policy;
      showModelCard(await fetchInfo());
    }
  };
  ws.onclose = () => window.setTimeout(stream, 2000);
}

const NARROW = window.matchMedia("(max-width: 1100px)");

function setSide(open) {
  const side = document.getElementById("side");
  const toggle = document.getElementById("side-toggle");
  side.classList.toggle("collapsed", !open);
  toggle.textContent = open ? "«" : "»";
  toggle.setAttribute("aria-expanded", String(open));
}

function pressViewerButton(label) {
  // The viewer is served from this origin, so its panel's per-tab buttons can be pressed from here.
  const doc = document.getElementById("viewer").contentDocument;
  const button = doc && [...doc.querySelectorAll("button")].find((b) => b.textContent.trim() === label);
  if (button) button.click();
  return Boolean(button);
}

function setPresenting(on, { viewer = true } = {}) {
  document.body.classList.toggle("present", on);
  setSide(!on && !NARROW.matches);
  if (viewer) pressViewerButton(on ? "Presentation mode" : "Leave presentation mode");
}

async function main() {
  const token = takeToken();
  const world = window.capturelabWorld;
  if (world) await world.ready; // which world this tab shows (worlds.js)
  const own = Boolean(world && world.id);
  const info = await fetchInfo();
  setSide(!NARROW.matches);
  document.getElementById("side-toggle").onclick = () =>
    setSide(document.getElementById("side").classList.contains("collapsed"));
  document.getElementById("present").onclick = () =>
    setPresenting(!document.body.classList.contains("present"));
  if (info.present) setPresenting(true, { viewer: false }); // serve --present starts the viewer in it too
  watchViewer();
  document.getElementById("viewer").src = own ? world.viewerPath() : viewerUrl(info.viser, token);
  showModelCard(info);
  if (own) world.showAccess();
  else await showAccess(info, token);
  stream();
}

main();
