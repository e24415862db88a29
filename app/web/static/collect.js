// capturelab class board, results: every world's last episode (GET /api/class/collect) as a table
// and two plots: each captured world's measured post-capture spin against the predicted h/I (the
// diagonal is where they agree), and each world's capture time by its start.
// Plain ES2017, no dependencies; the board's call() adds the token.
"use strict";

const SVG_NS = "http://www.w3.org/2000/svg";
const PLOT = { width: 420, height: 300, left: 56, right: 12, top: 28, bottom: 44 };
const DEG = 180 / Math.PI;

function svgElement(name, attributes, text) {
  const el = document.createElementNS(SVG_NS, name);
  for (const [key, value] of Object.entries(attributes)) el.setAttribute(key, value);
  if (text !== undefined) el.textContent = text;
  return el;
}

function extent(values, floor = -Infinity) {
  // The values' range with zero, padded by a tenth, never below floor.
  const lo = Math.min(...values, 0);
  const hi = Math.max(...values, 0);
  const pad = 0.1 * (hi - lo || 1);
  return [Math.max(lo - pad, floor), hi + pad];
}

function tick(v) {
  return (Math.abs(v) < 0.05 ? 0 : v).toFixed(1);
}

function axes(svg, title, xLabel, yLabel, xRange, yRange, xTicks) {
  // Scales from data to pixels, the frame, the ticks and the labels.
  const sx = (x) => PLOT.left + ((x - xRange[0]) / (xRange[1] - xRange[0])) * (PLOT.width - PLOT.left - PLOT.right);
  const sy = (y) => PLOT.height - PLOT.bottom - ((y - yRange[0]) / (yRange[1] - yRange[0])) * (PLOT.height - PLOT.top - PLOT.bottom);
  svg.append(svgElement("text", { x: PLOT.width / 2, y: 16, "text-anchor": "middle", class: "title" }, title));
  svg.append(svgElement("rect", { x: PLOT.left, y: PLOT.top, width: PLOT.width - PLOT.left - PLOT.right,
    height: PLOT.height - PLOT.top - PLOT.bottom, class: "frame" }));
  for (const [value, label] of xTicks) {
    svg.append(svgElement("text", { x: sx(value), y: PLOT.height - PLOT.bottom + 16, "text-anchor": "middle" }, label));
  }
  for (let i = 0; i <= 4; i++) {
    const y = yRange[0] + (i / 4) * (yRange[1] - yRange[0]);
    svg.append(svgElement("text", { x: PLOT.left - 6, y: sy(y) + 4, "text-anchor": "end" }, tick(y)));
  }
  svg.append(svgElement("text", { x: PLOT.width / 2, y: PLOT.height - 8, "text-anchor": "middle" }, xLabel));
  svg.append(svgElement("text", { x: 14, y: PLOT.height / 2, "text-anchor": "middle",
    transform: `rotate(-90 14 ${PLOT.height / 2})` }, yLabel));
  return [sx, sy];
}

function point(svg, x, y, row, data) {
  const dot = svgElement("circle", { cx: x, cy: y, r: 5, class: "point", "data-world": row.world, ...data });
  dot.append(svgElement("title", {}, `world ${row.world} (${row.pilot || "no name"})`));
  svg.append(dot);
}

function spinPlot(rows) {
  const captured = rows.filter((r) => r.outcome === "captured" && r.post_capture_rate_measured !== null);
  const svg = svgElement("svg", { id: "spin-plot", viewBox: `0 0 ${PLOT.width} ${PLOT.height}`, role: "img",
    "aria-label": "Measured post-capture spin against the predicted h over I, per world" });
  const values = captured.flatMap((r) => [r.post_capture_rate_predicted * DEG, r.post_capture_rate_measured * DEG]);
  const range = extent(values);
  const ticks = [0, 1, 2, 3, 4].map((i) => range[0] + (i / 4) * (range[1] - range[0])).map((v) => [v, tick(v)]);
  const [sx, sy] = axes(svg, "Spin after capture [deg/s]", "predicted h_total / I_total", "measured", range, range, ticks);
  svg.append(svgElement("line", { x1: sx(range[0]), y1: sy(range[0]), x2: sx(range[1]), y2: sy(range[1]), class: "diagonal" }));
  for (const r of captured) {
    const predicted = r.post_capture_rate_predicted * DEG;
    const measured = r.post_capture_rate_measured * DEG;
    point(svg, sx(predicted), sy(measured), r, { "data-predicted": predicted.toFixed(3), "data-measured": measured.toFixed(3) });
  }
  return svg;
}

function timePlot(rows) {
  const captured = rows.filter((r) => r.outcome === "captured" && r.capture_time !== null);
  const starts = [...new Set(rows.map((r) => r.initial_condition))].sort();
  const svg = svgElement("svg", { id: "time-plot", viewBox: `0 0 ${PLOT.width} ${PLOT.height}`, role: "img",
    "aria-label": "Capture time by start, per world" });
  const yRange = extent(captured.map((r) => r.capture_time), 0);
  const ticks = starts.map((s, i) => [i, s]);
  const [sx, sy] = axes(svg, "Capture time by start", "start", "capture time [s]", [-0.5, starts.length - 0.5], yRange, ticks);
  for (const r of captured) {
    point(svg, sx(starts.indexOf(r.initial_condition)), sy(r.capture_time), r, { "data-time": r.capture_time.toFixed(2) });
  }
  return svg;
}

function resultsTable(columns, rows) {
  const table = document.createElement("table");
  const head = table.createTHead().insertRow();
  for (const c of columns) head.append(Object.assign(document.createElement("th"), { textContent: c }));
  const body = table.createTBody();
  for (const r of rows) {
    const tr = body.insertRow();
    for (const c of columns) {
      const v = r[c];
      tr.insertCell().textContent = typeof v === "number" && !Number.isInteger(v) ? v.toPrecision(4) : v === null ? "" : String(v);
    }
  }
  return table;
}

async function showResults() {
  const reply = await call("/api/class/collect");
  const section = document.getElementById("results");
  if (!reply.ok) {
    section.textContent = (await reply.json()).detail;
    return;
  }
  const { columns, rows } = await reply.json();
  section.replaceChildren();
  if (!rows.length) {
    section.textContent = "No world has finished an episode yet.";
    return;
  }
  const plots = Object.assign(document.createElement("div"), { className: "plots" });
  plots.append(spinPlot(rows), timePlot(rows));
  const table = Object.assign(document.createElement("div"), { className: "table" });
  table.append(resultsTable(columns, rows));
  section.append(plots, table);
}

window.capturelabResults = { show: showResults };
