// The live dashboard: frames arrive over server-sent events (/events); controls are
// POSTed to /api/control, which sends them to the world's control queryable.
"use strict";

let meta = null;
let field = null;
let lastFrame = null;
window.framesReceived = 0;

function setHTML(id, html) {
  const element = document.getElementById(id);
  if (element && element.innerHTML !== html) element.innerHTML = html;
}

function logReply(reply) {
  const log = document.getElementById("control-log");
  const line = document.createElement("div");
  const request = reply.request ? JSON.stringify(reply.request) : "";
  line.textContent = `${reply.ok ? "ok" : "refused"} at tick ${reply.tick ?? "?"}: ${reply.message} ${request}`;
  line.className = reply.ok ? "" : "penalized";
  log.prepend(line);
}

async function control(request) {
  const reply = await postJSON("/api/control", request);
  logReply(reply);
  return reply;
}

function value(id) {
  return Number(document.getElementById(id).value);
}

function bindControls() {
  const on = (id, handler) => document.getElementById(id).addEventListener("click", handler);
  // Every link: SetChannel; one team or one link: the world's ChannelChange (when it has one).
  const scoped = (fields) => {
    const scope = document.getElementById("channel-scope").value;
    if (!scope) return control({type: "SetChannel", ...fields});
    const [kind, what] = scope.split(":");
    return control({type: "ChannelChange", ...fields, ...(kind === "team" ? {team: Number(what)} : {link: what})});
  };
  if (meta.controls.includes("ChannelChange")) {
    const select = document.getElementById("channel-scope");
    for (const team of [1, 2]) select.add(new Option(`team ${team}`, `team:${team}`));
    for (const a of meta.robots) for (const b of meta.robots) {
      if (a !== b && a.split(".")[0] === b.split(".")[0]) select.add(new Option(`link ${a}->${b}`, `link:${a}->${b}`));
    }
  } else {
    document.getElementById("channel-scope").disabled = true;
  }
  on("inject-loss", () => scoped({loss: value("loss-value")}));
  on("inject-delay", () => scoped({delay_ms: Math.round(value("delay-value"))}));
  on("clear-channel", () => scoped({loss: 0, delay_ms: 0}));
  const robotChoice = () => document.getElementById("teleport-robot").value.split(".").map(Number);
  if (meta.controls.includes("PushRobot")) {
    on("push", () => {
      const [team, player] = robotChoice();
      control({type: "PushRobot", team, player, impulse_x_ns: value("push-x"), impulse_y_ns: value("push-y")});
    });
  } else {
    document.getElementById("push").disabled = true;
  }
  on("pause", () => control({type: "Pause"}));
  on("resume", () => control({type: "Resume"}));
  on("step", () => control({type: "Step", ticks: Math.max(1, Math.round(value("step-ticks")))}));
  on("set-state", () => control({type: "SetGameState", state: document.getElementById("state-value").value,
                                 kicking_team: Number(document.getElementById("kicking-value").value)}));
  on("teleport", () => {
    const [team, player] = document.getElementById("teleport-robot").value.split(".").map(Number);
    control({type: "TeleportRobot", team, player,
             pose_field: [value("teleport-x"), value("teleport-y"), value("teleport-theta")]});
  });
  on("place-ball", () => control({type: "PlaceBall", x_mm: value("ball-x"), y_mm: value("ball-y"),
                                  vx_mmps: value("ball-vx"), vy_mmps: value("ball-vy")}));
  if (meta.penalize) {
    const p = meta.penalize;
    const select = document.getElementById("penalty-value");
    for (const name of p.penalties) select.add(new Option(name, name));
    select.disabled = false;
    document.getElementById("penalize").disabled = false;
    document.getElementById("unpenalize").disabled = !p.unpenalize;
    setHTML("penalize-note", `the robot chosen under teleport; requests ${esc(p.penalize)} / ${esc(p.unpenalize || "-")}`);
    on("penalize", () => {
      const [team, player] = robotChoice();
      control({type: p.penalize, team, player, penalty: select.value});
    });
    on("unpenalize", () => {
      const [team, player] = robotChoice();
      control({type: p.unpenalize, team, player});
    });
  }
  document.getElementById("embed-3d").addEventListener("change", (event) => {
    document.getElementById("view3d-holder").innerHTML = event.target.checked
      ? '<iframe class="view3d" src="/view?overlay=0"></iframe>'
      : 'meshcat 3D view: <a href="/view" target="_blank">/view</a>';
  });
  for (const id of ["show-beliefs", "show-links", "show-hypotheses", "show-team-balls"]) {
    document.getElementById(id).addEventListener("change", () => drawField());
  }
}

function drawField() {
  if (!field) return;
  field.draw(lastFrame, {beliefs: document.getElementById("show-beliefs").checked,
                         balls: document.getElementById("show-beliefs").checked,
                         links: document.getElementById("show-links").checked,
                         hypotheses: document.getElementById("show-hypotheses").checked,
                         teamBalls: document.getElementById("show-team-balls").checked});
}

function penaltyText(penalty) {
  if (!penalty) return ABSENT;
  if (penalty.penalty === "none") return "none";
  return `<span class="penalized">${esc(penalty.penalty)}${penalty.secs_till_unpenalised ? " " + penalty.secs_till_unpenalised + " s" : ""}</span>`;
}

function poseError(robot) {
  if (!robot.truth || !robot.belief || !robot.belief.pose) return null;
  const [x, y] = robot.truth.pose, [bx, by] = robot.belief.pose;
  return Math.hypot(x - bx, y - by);
}

function renderRobots(frame) {
  const rows = [];
  for (const [name, robot] of Object.entries(frame.robots)) {
    const b = robot.belief || {};
    const tm = robot.team_message || {};
    const c = robot.cycles;
    const quality = b.quality === undefined ? null : b.quality;
    rows.push(`<tr data-robot="${name}" class="team${robot.team}">
      <td><b>${name}</b>${robot.truth && !robot.truth.active ? ' <span class="penalized">inactive</span>' : ""}</td>
      <td data-field="penalty">${penaltyText(robot.penalty)}</td>
      <td data-field="role">${show(b.role)}</td>
      <td data-field="symbol">${show(robot.team_message ? tm.soccer_symbol : null)}</td>
      <td data-field="option-path">${show(optionPath(robot.behaviour))}</td>
      <td data-field="quality">${quality === null ? ABSENT : `<span class="bar" style="width:${Math.round(40 * quality)}px"></span>${quality.toFixed(2)}`}</td>
      <td class="num" data-field="pose-error">${show(poseError(robot), num(0))}</td>
      <td class="num" data-field="pose-std">${fmtStd(b)}</td>
      <td class="num" data-field="hypotheses">${show(b.hypothesis_count)}</td>
      <td data-field="team-ball">${fmtTeamBall(b)}</td>
      <td class="num" data-field="cycles">${c.answers} (${c.cognition})</td>
      <td class="num" data-field="behind">${show(c.behind_ticks)}</td>
      <td data-field="lagging">${c.lagging_now ? '<span class="penalized">now</span>' : "no"}${c.lagging_reports ? ` (${c.lagging_reports} s)` : ""}</td>
      <td data-field="cycle-ms">${show(c.cycle_ms)}</td>
      <td data-field="robot-game-state">${show(b.game_state)}</td></tr>`);
  }
  setHTML("robots-body", rows.join(""));
}

function linkCells(l) {
  const w = l.world;
  const judged = w && w.delivered !== undefined ? w.delivered + w.lost : null;
  const loss = w && judged ? w.lost / judged : (w ? null : l.loss);
  const delay = w && w.delay_mean_ms !== undefined && w.delay_mean_ms !== null
    ? `${w.delay_mean_ms.toFixed(0)} &plusmn; ${show(w.delay_std_ms, num(0))}`
    : (l.delay_mean_ms === null ? ABSENT : `${l.delay_mean_ms.toFixed(0)} (observed)`);
  const wv = (key) => (w && w[key] !== undefined ? show(w[key]) : ABSENT);
  return `<td>${l.from}</td><td>${l.to}</td>
    <td class="num" data-field="observed">${l.sent} / ${l.delivered} / ${l.lost}</td>
    <td class="num" data-field="world-sent">${wv("sent")}</td><td class="num" data-field="world-delivered">${wv("delivered")}</td>
    <td class="num" data-field="world-lost">${wv("lost")}</td><td class="num">${wv("duplicated")}</td>
    <td class="num">${wv("in_flight")}</td>
    <td class="num" data-field="loss">${fmtPercent(loss)}</td><td class="num" data-field="delay">${delay}</td>
    <td class="state-${l.state}">${l.state}</td>`;
}

function channelTotals(channel) {
  if (!channel) return ABSENT;
  return Object.entries(channel.teams).map(([team, t]) =>
    `team ${team}: sent ${t.sent}, delivered ${t.delivered}, lost ${t.lost}` +
    (t.budget_used !== undefined ? `, budget used ${t.budget_used}` : "") +
    (t.rejected ? `, rejected ${t.rejected}` : "")).join("; ") + ` (at ${fmtSim(channel.t)})`;
}

function renderLinks(frame) {
  const rows = frame.links.map((l) => `<tr data-link="${l.from}-${l.to}">${linkCells(l)}</tr>`);
  setHTML("links-body", rows.length ? rows.join("") : `<tr><td colspan="11" class="note">no team message seen yet</td></tr>`);
  setHTML("channel-world", channelTotals(frame.channel));
  const here = frame.channel_set_here;
  const setting = (v, unit) => (v === null || v === undefined ? "unchanged" : v + unit);
  setHTML("channel-here", here ? `loss ${setting(here.loss, "")}, delay ${setting(here.delay_ms, " ms")} (tick ${here.tick})` : "nothing");
}

function syncRobotChoices(names) {
  if (names.join() === meta.robots.join()) return;
  meta.robots = names;  // the match has other robots than the page was told (no --config)
  for (const id of ["teleport-robot", "click-target"]) {
    const select = document.getElementById(id);
    for (const option of [...select.options]) if (option.value.includes(".")) option.remove();
    for (const name of names) select.add(new Option(`robot ${name}`, name));
  }
}

function render(frame) {
  syncRobotChoices(Object.keys(frame.robots));
  lastFrame = frame;
  window.framesReceived += 1;
  window.lastFrame = frame;
  const gc = frame.gc;
  setHTML("sim-time", fmtSim(frame.t));
  setHTML("tick", show(frame.tick));
  setHTML("rtf", frame.status ? frame.status.real_time_factor.toFixed(2) : ABSENT);
  setHTML("world-paused", frame.world ? (frame.world.paused ? '<b class="penalized">paused</b>' : "running") : "");
  setHTML("score-1", frame.score ? String(frame.score[0]) : ABSENT);
  setHTML("score-2", frame.score ? String(frame.score[1]) : ABSENT);
  setHTML("clock", gc ? fmtClock(gc.secs_remaining) : ABSENT);
  setHTML("game-state", show(frame.game_state));
  setHTML("set-play", gc ? esc(gc.set_play) : ABSENT);
  setHTML("kicking-team", gc ? show(gc.kicking_team) : ABSENT);
  setHTML("half", gc ? (gc.first_half ? "first" : "second") : ABSENT);
  setHTML("game-phase", gc ? esc(gc.game_phase) : ABSENT);
  setHTML("secondary-time", gc ? fmtClock(gc.secondary_time) : ABSENT);
  setHTML("budget", gc ? `${gc.teams[0].message_budget} / ${gc.teams[1].message_budget}` : ABSENT);
  setHTML("packet", gc ? `#${gc.packet_number}` : ABSENT);
  if (gc) {
    for (const team of gc.teams) {
      setHTML(`team-name-${team.team}`, `team ${team.team} (#${team.number}, ${esc(team.field_player_colour)}, keeper ${team.goalkeeper})`);
    }
  }
  renderRobots(frame);
  renderLinks(frame);
  drawField();
}

async function main() {
  meta = await getJSON("/api/meta");
  document.getElementById("match-id").textContent = meta.match_id;
  document.getElementById("mode").textContent = meta.mode;
  document.querySelector("#robots tbody").id = "robots-body";
  document.querySelector("#links tbody").id = "links-body";
  const select = document.getElementById("teleport-robot");
  const target = document.getElementById("click-target");
  for (const name of meta.robots) {
    select.add(new Option(`robot ${name}`, name));
    target.add(new Option(`robot ${name}`, name));
  }
  field = new FieldView(document.getElementById("field"), meta.field);
  field.onClick = ([x, y]) => {
    const what = target.value;
    if (what === "ball") {
      document.getElementById("ball-x").value = x; document.getElementById("ball-y").value = y;
      control({type: "PlaceBall", x_mm: x, y_mm: y, vx_mmps: 0, vy_mmps: 0});
    } else if (what) {
      const [team, player] = what.split(".").map(Number);
      const robot = lastFrame && lastFrame.robots[what];
      const theta = robot && robot.truth ? robot.truth.pose[2] : 0;
      control({type: "TeleportRobot", team, player, pose_field: [x, y, theta]});
    }
  };
  bindControls();
  const events = new EventSource("/events");
  events.addEventListener("open", () => setHTML("connection", "live"));
  events.addEventListener("error", () => setHTML("connection", '<span class="penalized">disconnected</span>'));
  events.addEventListener("frame", (event) => render(JSON.parse(event.data)));
  drawField();
}

main();
