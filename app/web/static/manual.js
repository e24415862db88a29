// capturelab "You fly": the keys of manual guidance. Held keys become the six desired
// accelerations (the server's key map and bounds, GET /api/manual), sent with POST /api/manual
// whenever the set of held keys changes; a released key gives its axis zero. The keys are taken
// on this page and inside the embedded viewer (same origin), before the viewer's own listeners,
// and none of them is a camera key of the viewer. Typing in a text field is left alone.
"use strict";

const MANUAL_TOKEN_KEY = "capturelab-token";

const manual = {
  keys: {}, // KeyboardEvent.code -> [axis, sign]
  bounds: [],
  held: new Set(),
  lastSent: null,
  lastPress: null, // {code, time (ms since the epoch)} of the latest key press taken
  refused: null, // the server's reason for the latest refused command, if any
  sending: false,
};

function manualCommand() {
  const command = manual.bounds.map(() => 0);
  for (const code of manual.held) {
    const [axis, sign] = manual.keys[code];
    command[axis] = sign * manual.bounds[axis]; // opposite keys held together: the later wins
  }
  return command;
}

async function sendManual() {
  // One request at a time, so a press and its release never overtake each other on the way.
  if (manual.sending) return;
  manual.sending = true;
  try {
    for (;;) {
      const command = manualCommand();
      const text = JSON.stringify(command);
      if (text === manual.lastSent) break;
      const token = sessionStorage.getItem(MANUAL_TOKEN_KEY);
      const headers = { "Content-Type": "application/json" };
      if (token) headers.Authorization = `Bearer ${token}`;
      const body = JSON.stringify({ acceleration: command });
      const url = window.capturelabWorld ? window.capturelabWorld.api("/manual") : "/api/manual";
      const reply = await fetch(url, { method: "POST", headers, body });
      manual.refused = reply.ok ? null : (await reply.json()).detail;
      manual.lastSent = reply.ok ? text : null;
      if (!reply.ok) break; // refused (not flying by hand, or a watching tab): the next change tries again
    }
  } finally {
    manual.sending = false;
  }
}

function typing(event) {
  const t = event.target;
  return Boolean(t && t.closest && t.closest("input, textarea, select, [contenteditable='true']"));
}

function onKey(event) {
  if (!(event.code in manual.keys) || typing(event) || event.ctrlKey || event.metaKey || event.altKey) return;
  event.preventDefault();
  event.stopImmediatePropagation();
  if (event.type === "keydown") {
    if (event.repeat || manual.held.has(event.code)) return;
    manual.held.add(event.code);
    manual.lastPress = { code: event.code, time: performance.timeOrigin + performance.now() };
  } else {
    manual.held.delete(event.code);
  }
  sendManual();
}

function releaseAll() {
  if (manual.held.size === 0) return;
  manual.held.clear();
  sendManual();
}

function listenOn(win) {
  for (const type of ["keydown", "keyup"]) win.addEventListener(type, onKey, true);
  win.addEventListener("blur", releaseAll);
}

async function startManual() {
  const info = await (await fetch("/api/manual")).json();
  manual.keys = info.keys;
  manual.bounds = info.bounds;
  listenOn(window);
  const viewer = document.getElementById("viewer");
  // The viewer's window is replaced whenever it navigates: listen again after each load.
  viewer.addEventListener("load", () => {
    try {
      listenOn(viewer.contentWindow);
    } catch (err) {
      console.warn("capturelab: the viewer is on another origin; keys work on this page only", err);
    }
  });
}

window.capturelabManual = manual;
startManual();
