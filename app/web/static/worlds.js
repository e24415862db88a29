// capturelab worlds: this tab either watches the class world or flies a private world of its own
// ("My own world", POST /api/worlds). The world's id is kept for this tab only (sessionStorage), so
// a reload returns to the same world; a world the server freed (idle too long) is forgotten here.
// app.js and manual.js address the chosen world through window.capturelabWorld.
"use strict";

const WORLD_KEY = "capturelab-world";

const capturelabWorld = {
  id: sessionStorage.getItem(WORLD_KEY),
  api(path) {
    // "/manual" -> the chosen world's route: /api/manual (class) or /api/worlds/{id}/manual (own)
    return this.id ? `/api/worlds/${this.id}${path}` : `/api${path}`;
  },
  viewerPath() {
    return `/worlds/${this.id}/viser/`;
  },
  ready: null,
};

function worldNote(text) {
  document.getElementById("world-note").textContent = text;
}

async function flyOwnWorld() {
  const reply = await fetch("/api/worlds", { method: "POST" });
  const body = await reply.json();
  if (!reply.ok) {
    worldNote(body.detail); // the class is full, or this computer has its share of worlds
    return;
  }
  sessionStorage.setItem(WORLD_KEY, body.id);
  window.location.reload();
}

function watchClass() {
  sessionStorage.removeItem(WORLD_KEY);
  window.location.reload();
}

function showWorldAccess() {
  const badge = document.getElementById("access");
  badge.textContent = "your own world: you steer it";
  badge.className = "badge control";
}

async function checkWorld() {
  const own = document.getElementById("world-own");
  const watch = document.getElementById("world-class");
  own.onclick = flyOwnWorld;
  watch.onclick = watchClass;
  if (capturelabWorld.id) {
    const reply = await fetch(capturelabWorld.api("/state"));
    if (reply.status === 404) {
      sessionStorage.removeItem(WORLD_KEY);
      capturelabWorld.id = null;
      worldNote("Your own world was freed (no tab showed it for a while); you watch the class.");
    }
  }
  own.setAttribute("aria-pressed", String(Boolean(capturelabWorld.id)));
  watch.setAttribute("aria-pressed", String(!capturelabWorld.id));
  document.body.classList.toggle("own-world", Boolean(capturelabWorld.id));
}

capturelabWorld.showAccess = showWorldAccess;
capturelabWorld.ready = checkWorld();
window.capturelabWorld = capturelabWorld;
