// The replay: frames (one per ground-truth message) come from /api/frames in chunks;
// every robot is shown at the same sim time. The page tells the server its frame
// (/api/cursor) so that the 3D view can follow.
"use strict";

const CHUNK = 100;
const MAX_CHUNKS = 60;
let meta = null;
let field = null;
let current = 0;
let playing = false;
let selected = null;
const chunks = new Map();  // chunk index -> Promise of frames
window.replayReady = false;
window.renderedFrame = -1;

function chunkOf(index) {
  const c = Math.floor(index / CHUNK);
  if (!chunks.has(c)) {
    chunks.set(c, getJSON(`/api/frames?start=${c * CHUNK}&count=${CHUNK}`).then((r) => r.frames));
    if (chunks.size > MAX_CHUNKS) chunks.delete(chunks.keys().next().value);
  }
  return chunks.get(c);
}

async function frameAt(index) {
  const frames = await chunkOf(index);
  return frames[index % CHUNK];
}

async function framesRange(start, end) {
  const out = [];
  for (let i = Math.max(0, start); i <= end; i++) out.push(await frameAt(i));
  return out;
}

let cursorTimer = null;
function postCursor(index) {
  if (!meta.meshcat) return;
  if (cursorTimer) return;
  cursorTimer = setTimeout(() => {
    cursorTimer = null;
    postJSON("/api/cursor", {frame: current});
  }, 100);
}

async function go(index) {
  index = Math.max(0, Math.min(meta.frames - 1, Math.round(index)));
  current = index;
  const frame = await frameAt(index);
  if (current !== index) return;  // a newer request won
  await render(frame);
  postCursor(index);
}

function robotRow(name, robot) {
  const b = robot.belief || {};
  const t = robot.truth;
  let error = null;
  if (t && b.pose) error = Math.hypot(t.pose[0] - b.pose[0], t.pose[1] - b.pose[1]);
  const age = robot.belief_t === null || robot.belief_t === undefined ? null : window.frameTime - robot.belief_t;
  return `<tr data-robot="${name}" class="team${robot.team}">
    <td><b>${name}</b></td>
    <td data-field="truth">${t ? fmtPose(t.pose) : ABSENT}</td>
    <td data-field="belief">${fmtPose(b.pose)}</td>
    <td class="num" data-field="error">${show(error, num(0))}</td>
    <td data-field="quality">${show(b.quality, num(2))}</td>
    <td data-field="ball">${b.ball ? Math.round(b.ball[0]) + ", " + Math.round(b.ball[1]) : ABSENT}</td>
    <td class="num" data-field="pose-std">${fmtStd(b)}</td>
    <td class="num" data-field="hypotheses">${show(b.hypothesis_count)}</td>
    <td data-field="team-ball">${fmtTeamBall(b)}</td>
    <td data-field="role">${show(b.role)}</td>
    <td data-field="symbol">${show(robot.team_message ? robot.team_message.soccer_symbol : null)}</td>
    <td data-field="option-path">${show(optionPath(robot.behaviour))}</td>
    <td class="num" data-field="belief-age">${show(age)}</td></tr>`;
}

function symbolRows(symbols) {
  const entries = Object.entries(symbols || {});
  if (!entries.length) return `<tr><td>${ABSENT}</td></tr>`;
  return entries.map(([k, v]) => `<tr><td>${esc(k)}</td><td data-symbol="${esc(k)}">${esc(JSON.stringify(v))}</td></tr>`).join("");
}

function optionTree(behaviour) {
  if (!behaviour || !behaviour.options.length) return ABSENT;
  return behaviour.options.map((o) => {
    const extra = [o.state ? `state ${o.state}` : null, o.option_ms !== undefined ? `${o.option_ms} ms` : null,
                   o.state_ms !== undefined ? `in state ${o.state_ms} ms` : null].filter(Boolean).join(", ");
    return `<div data-option="${esc(o.name)}">${"  ".repeat(o.depth || 0)}${esc(o.name)}${extra ? " (" + esc(extra) + ")" : ""}</div>`;
  }).join("");
}

async function renderBehaviour(frame) {
  const robot = frame.robots[selected];
  if (!robot) return;
  const behaviour = robot.behaviour;
  const note = meta.behaviour_topics.length
    ? `behaviour-log keys in this log: ${meta.behaviour_topics.map(esc).join(", ")}` +
      (robot.behaviour_t !== null && robot.behaviour_t !== undefined ? `; shown: logged at ${fmtSim(robot.behaviour_t)}` : "")
    : "absent: this log has no behaviour-log key (robot/&lt;t&gt;/&lt;p&gt;/behaviour); the history shows the beliefs instead";
  document.getElementById("behaviour-note").innerHTML = note;
  document.getElementById("option-tree").innerHTML = optionTree(behaviour);
  document.querySelector("#inputs tbody").innerHTML = symbolRows(behaviour && behaviour.inputs);
  document.querySelector("#outputs tbody").innerHTML = symbolRows(behaviour && behaviour.outputs);
  const length = Math.max(1, Number(document.getElementById("history-length").value) || 30);
  const frames = await framesRange(frame.frame - length + 1, frame.frame);
  if (current !== frame.frame) return;
  const rows = frames.reverse().map((f) => ({f, r: f.robots[selected] || {}}));
  let head, body;
  if (meta.behaviour_topics.length) {
    const inputs = new Set(), outputs = new Set();
    for (const {r} of rows) {
      if (r.behaviour) {
        Object.keys(r.behaviour.inputs || {}).forEach((k) => inputs.add(k));
        Object.keys(r.behaviour.outputs || {}).forEach((k) => outputs.add(k));
      }
    }
    head = `<tr><th>frame</th><th>sim s</th><th>option path</th>${[...inputs].map((k) => `<th>in: ${esc(k)}</th>`).join("")}` +
           `${[...outputs].map((k) => `<th>out: ${esc(k)}</th>`).join("")}</tr>`;
    body = rows.map(({f, r}) => {
      const b = r.behaviour;
      const cell = (set, key) => (b && set && key in set ? esc(JSON.stringify(set[key])) : ABSENT);
      return `<tr data-frame="${f.frame}"><td>${f.frame}</td><td>${(f.t / 1000).toFixed(2)}</td><td>${show(optionPath(b))}</td>` +
        [...inputs].map((k) => `<td>${cell(b && b.inputs, k)}</td>`).join("") +
        [...outputs].map((k) => `<td>${cell(b && b.outputs, k)}</td>`).join("") + "</tr>";
    }).join("");
  } else {
    head = "<tr><th>frame</th><th>sim s</th><th>truth</th><th>belief</th><th>quality</th><th>ball belief</th><th>role</th><th>game state</th></tr>";
    body = rows.map(({f, r}) => {
      const b = r.belief || {};
      return `<tr data-frame="${f.frame}"><td>${f.frame}</td><td>${(f.t / 1000).toFixed(2)}</td>` +
        `<td>${r.truth ? fmtPose(r.truth.pose) : ABSENT}</td><td>${fmtPose(b.pose)}</td><td>${show(b.quality, num(2))}</td>` +
        `<td>${b.ball ? Math.round(b.ball[0]) + ", " + Math.round(b.ball[1]) : ABSENT}</td><td>${show(b.role)}</td><td>${show(b.game_state)}</td></tr>`;
    }).join("");
  }
  document.querySelector("#history thead").innerHTML = head;
  document.querySelector("#history tbody").innerHTML = body;
  const extra = Object.entries(robot.extra || {});
  document.getElementById("extra").innerHTML = extra.length
    ? extra.map(([k, v]) => `<div><b>${esc(k)}</b> (${fmtSim(v.t)}): <code>${esc(JSON.stringify(v.message))}</code></div>`).join("")
    : "";
}

async function render(frame) {
  window.frameTime = frame.t;
  document.getElementById("frame-index").textContent = frame.frame;
  document.getElementById("frame-time").textContent = (frame.t / 1000).toFixed(2) + " s";
  document.getElementById("frame-tick").textContent = frame.tick;
  document.getElementById("score").innerHTML = frame.score ? `${frame.score[0]} : ${frame.score[1]}` : ABSENT;
  document.getElementById("game-state").innerHTML = show(frame.game_state);
  document.getElementById("set-play").innerHTML = frame.gc ? esc(frame.gc.set_play) : ABSENT;
  document.getElementById("clock").innerHTML = frame.gc ? fmtClock(frame.gc.secs_remaining) : ABSENT;
  document.getElementById("slider").value = frame.frame;
  document.getElementById("robots-body").innerHTML =
    Object.entries(frame.robots).map(([name, robot]) => robotRow(name, robot)).join("");
  const channel = frame.channel;
  document.getElementById("channel-world").innerHTML = channel
    ? Object.entries(channel.teams).map(([team, t]) => `team ${team}: sent ${t.sent}, delivered ${t.delivered}, lost ${t.lost}`).join("; ") +
      ` (at ${fmtSim(channel.t)})`
    : ABSENT;
  const controls = meta.controls.filter((c) => c.t <= frame.t).slice(-20).reverse();
  document.getElementById("controls").innerHTML = controls.length
    ? controls.map((c) => `<div>${fmtSim(c.t)}: ${esc(JSON.stringify(c.request))}</div>`).join("")
    : "no control request up to this frame";
  field.selected = selected;
  field.draw(frame);
  window.renderedFrame = frame.frame;
  window.lastFrame = frame;
  await renderBehaviour(frame);
}

function timeToFrame(ms) {
  const times = meta.times;
  let lo = 0, hi = times.length - 1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (times[mid] <= ms) lo = mid; else hi = mid - 1;
  }
  return lo;
}

function setPlaying(on) {
  playing = on;
  document.getElementById("play").innerHTML = on ? "||" : "&#x25B6;";
  if (on) {
    let startWall = performance.now();
    let startSim = meta.times[current];
    const tick = async () => {
      if (!playing) return;
      const speed = Number(document.getElementById("speed").value);
      const target = timeToFrame(startSim + (performance.now() - startWall) * speed);
      if (target >= meta.frames - 1) { await go(meta.frames - 1); setPlaying(false); return; }
      if (target !== current) await go(target);
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  }
}

function renderTabs() {
  document.getElementById("robot-tabs").innerHTML = meta.robots.map((name) =>
    `<button data-tab="${name}" class="${name === selected ? "active" : ""}">${name}</button>`).join(" ");
  for (const button of document.querySelectorAll("#robot-tabs button")) {
    button.addEventListener("click", () => { selected = button.dataset.tab; renderTabs(); go(current); });
  }
}

async function main() {
  while (true) {
    meta = await getJSON("/api/meta");
    document.getElementById("log-name").textContent = meta.log;
    if (!meta.loading) break;
    document.getElementById("load-state").textContent = `loading ${(100 * meta.progress).toFixed(0)} %`;
    await new Promise((r) => setTimeout(r, 300));
  }
  if (meta.error) {
    window.replayError = meta.error;
    document.getElementById("load-state").innerHTML = `<span class="penalized">${esc(meta.error)}</span>`;
    return;
  }
  document.getElementById("load-state").textContent = `${meta.frames} frames, ${(meta.times[meta.times.length - 1] / 1000).toFixed(1)} s`;
  document.getElementById("match-id").textContent = meta.match_id || "?";
  document.getElementById("frame-count").textContent = meta.frames;
  const slider = document.getElementById("slider");
  slider.max = meta.frames - 1;
  slider.addEventListener("input", () => go(Number(slider.value)));
  field = new FieldView(document.getElementById("field"), meta.field);
  field.onClick = ([x, y]) => {  // select the robot nearest to the click
    const frame = window.lastFrame;
    if (!frame) return;
    let best = null, bestD = 600;
    for (const [name, r] of Object.entries(frame.robots)) {
      if (!r.truth) continue;
      const d = Math.hypot(r.truth.pose[0] - x, r.truth.pose[1] - y);
      if (d < bestD) { best = name; bestD = d; }
    }
    if (best) { selected = best; renderTabs(); go(current); }
  };
  selected = meta.robots[0] || null;
  renderTabs();
  const on = (id, handler) => document.getElementById(id).addEventListener("click", handler);
  on("rewind", () => { setPlaying(false); go(0); });
  on("step-back", () => { setPlaying(false); go(current - 1); });
  on("step", () => { setPlaying(false); go(current + 1); });
  on("play", () => setPlaying(!playing));
  on("jump-go", () => {
    const text = document.getElementById("jump").value.trim();
    if (!text) return;
    setPlaying(false);
    go(text.startsWith("#") ? Number(text.slice(1)) : timeToFrame(Number(text) * 1000));
  });
  document.getElementById("history-length").addEventListener("change", () => go(current));
  document.addEventListener("keydown", (event) => {
    if (event.target.tagName === "INPUT" && event.target.type === "text") return;
    if (event.key === "ArrowRight") { setPlaying(false); go(current + 1); }
    else if (event.key === "ArrowLeft") { setPlaying(false); go(current - 1); }
    else if (event.key === " ") { event.preventDefault(); setPlaying(!playing); }
    else if (event.key === "Home") { setPlaying(false); go(0); }
  });
  if (meta.meshcat) {
    document.getElementById("view3d-section").style.display = "";
    document.getElementById("view3d").src = "/view";
  }
  await go(0);
  window.replayReady = true;
}

main();
