// Shared by the dashboard and the replay: formatting ("absent" for what the match does
// not publish) and the 2D field view (ground truth and every robot's beliefs).
"use strict";

const TEAM_COLOURS = {1: "#1f5fd6", 2: "#d62f1f"};
const ABSENT = '<span class="absent" title="not published by the match (yet)">absent</span>';

function esc(text) {
  return String(text).replace(/[&<>"']/g, (c) => ({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;"}[c]));
}

function show(value, format) {
  if (value === null || value === undefined) return ABSENT;
  return format ? format(value) : esc(value);
}

function num(digits) {
  return (v) => Number(v).toFixed(digits);
}

function fmtPose(pose) {
  if (!pose) return ABSENT;
  return `<span data-pose="${pose.join(",")}">${Math.round(pose[0])}, ${Math.round(pose[1])}, ${Number(pose[2]).toFixed(2)}</span>`;
}

function fmtClock(seconds) {
  if (seconds === null || seconds === undefined) return ABSENT;
  const sign = seconds < 0 ? "-" : "";
  const s = Math.abs(seconds);
  return sign + Math.floor(s / 60) + ":" + String(s % 60).padStart(2, "0");
}

function fmtSim(ms) {
  return ms === null || ms === undefined ? ABSENT : (ms / 1000).toFixed(2) + " s";
}

function fmtPercent(v) {
  return v === null || v === undefined ? ABSENT : (100 * v).toFixed(0) + " %";
}

// Team ball of a robot's beliefs: "x, y (age ms)".
function fmtTeamBall(belief) {
  if (!belief || !belief.team_ball) return ABSENT;
  const age = belief.team_ball_age_ms;
  return `<span data-team-ball="${belief.team_ball.join(",")}">${Math.round(belief.team_ball[0])}, ${Math.round(belief.team_ball[1])}</span>` +
    (age !== null && age !== undefined && age >= 0 ? ` (${age} ms)` : "");
}

// Standard deviations of the pose belief: "x, y mm / theta rad".
function fmtStd(belief) {
  if (!belief || !belief.std) return ABSENT;
  const [x, y, t] = belief.std;
  return `<span data-std="${belief.std.join(",")}">${Math.round(x)}, ${Math.round(y)} / ${t.toFixed(2)}</span>`;
}

function optionPath(behaviour) {
  if (!behaviour || !behaviour.option_path || behaviour.option_path.length === 0) return null;
  return behaviour.option_path.join(" > ");
}

async function getJSON(url) {
  const response = await fetch(url);
  return response.json();
}

async function postJSON(url, body) {
  const response = await fetch(url, {method: "POST", headers: {"Content-Type": "application/json"},
                                     body: JSON.stringify(body)});
  return response.json();
}

// ---------------------------------------------------------------------------- 2D field
class FieldView {
  constructor(canvas, field) {
    this.canvas = canvas;
    this.field = field;  // FieldDimensions and line segments from /api/meta
    this.selected = null;
    this.onClick = null;
    canvas.addEventListener("click", (event) => {
      if (this.onClick) this.onClick(this.toField(event));
    });
  }

  get scale() {
    const f = this.field;
    const w = f.length_mm + 2 * f.border_mm, h = f.width_mm + 2 * f.border_mm;
    return Math.min(this.canvas.width / w, this.canvas.height / h);
  }

  px(x, y) {
    const s = this.scale;
    return [this.canvas.width / 2 + x * s, this.canvas.height / 2 - y * s];
  }

  toField(event) {
    const rect = this.canvas.getBoundingClientRect();
    const cx = (event.clientX - rect.left) * this.canvas.width / rect.width;
    const cy = (event.clientY - rect.top) * this.canvas.height / rect.height;
    const s = this.scale;
    return [Math.round((cx - this.canvas.width / 2) / s), Math.round((this.canvas.height / 2 - cy) / s)];
  }

  drawField(ctx) {
    const f = this.field, s = this.scale;
    ctx.fillStyle = "#2e8b2e";
    ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);
    ctx.strokeStyle = "#fff";
    ctx.lineWidth = Math.max(1, f.line_width_mm * s);
    for (const [[x1, y1], [x2, y2]] of f.line_segments) {
      ctx.beginPath();
      ctx.moveTo(...this.px(x1, y1));
      ctx.lineTo(...this.px(x2, y2));
      ctx.stroke();
    }
    ctx.beginPath();
    ctx.arc(...this.px(0, 0), f.centre_circle_diameter_mm / 2 * s, 0, 2 * Math.PI);
    ctx.stroke();
    for (const side of [-1, 1]) {
      const x = side * f.half_length_mm;
      const half = f.goal_inner_width_mm / 2;
      ctx.fillStyle = "rgba(255,255,255,0.35)";
      const [gx, gy] = this.px(Math.min(x, x + side * f.goal_depth_mm), half);
      ctx.fillRect(gx, gy, f.goal_depth_mm * s, 2 * half * s);
    }
  }

  // A pose hypothesis: a small arrow, opacity by its weight (as in the 3D view).
  drawHypothesis(ctx, hypothesis, colour) {
    const [hx, hy, theta, weight] = hypothesis;
    const length = Math.max(8, 300 * this.scale);
    const [x, y] = this.px(hx, hy);
    const [ex, ey] = [x + length * Math.cos(theta), y - length * Math.sin(theta)];
    ctx.save();
    ctx.globalAlpha = 0.15 + 0.85 * Math.min(1, Math.max(0, weight));
    ctx.strokeStyle = ctx.fillStyle = colour;
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(x, y);
    ctx.lineTo(ex, ey);
    ctx.stroke();
    const head = Math.max(4, length / 3);
    ctx.beginPath();
    ctx.moveTo(ex, ey);
    ctx.lineTo(ex - head * Math.cos(theta - 0.4), ey + head * Math.sin(theta - 0.4));
    ctx.lineTo(ex - head * Math.cos(theta + 0.4), ey + head * Math.sin(theta + 0.4));
    ctx.fill();
    ctx.restore();
  }

  // The 2-sigma ellipse of the believed position (model.pose_spread), around the believed pose.
  drawEllipse(ctx, pose, ellipse, colour) {
    const [major, minor, angle] = ellipse;
    const [x, y] = this.px(pose[0], pose[1]);
    ctx.save();
    ctx.strokeStyle = colour;
    ctx.lineWidth = 1.5;
    ctx.setLineDash([2, 2]);
    ctx.beginPath();
    ctx.ellipse(x, y, Math.max(1, major * this.scale), Math.max(1, minor * this.scale), -angle, 0, 2 * Math.PI);
    ctx.stroke();
    ctx.restore();
  }

  // The team ball of a team: a diamond in the team colour (a robot's own ball is a ring).
  drawTeamBall(ctx, ball, colour) {
    const [x, y] = this.px(ball[0], ball[1]);
    const r = Math.max(6, 110 * this.scale);
    ctx.save();
    ctx.strokeStyle = colour;
    ctx.lineWidth = 3;
    ctx.beginPath();
    ctx.moveTo(x, y - r); ctx.lineTo(x + r, y); ctx.lineTo(x, y + r); ctx.lineTo(x - r, y);
    ctx.closePath();
    ctx.stroke();
    ctx.restore();
  }

  drawRobot(ctx, pose, colour, label, options) {
    const s = this.scale;
    const r = Math.max(5, 150 * s);
    const [x, y] = this.px(pose[0], pose[1]);
    ctx.save();
    ctx.lineWidth = options.ghost ? 2 : 1.5;
    ctx.strokeStyle = options.ghost ? colour : "#fff";
    ctx.fillStyle = options.ghost ? "rgba(0,0,0,0)" : colour;
    if (options.ghost) ctx.setLineDash([4, 3]);
    ctx.beginPath();
    ctx.arc(x, y, r, 0, 2 * Math.PI);
    ctx.fill();
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.beginPath();
    ctx.moveTo(x, y);
    ctx.lineTo(x + 1.8 * r * Math.cos(pose[2]), y - 1.8 * r * Math.sin(pose[2]));
    ctx.strokeStyle = options.ghost ? colour : "#fff";
    ctx.stroke();
    if (!options.ghost) {
      ctx.fillStyle = "#fff";
      ctx.font = `bold ${Math.round(r * 1.1)}px sans-serif`;
      ctx.textAlign = "center";
      ctx.textBaseline = "middle";
      ctx.fillText(label, x, y + 1);
      if (options.selected) {
        ctx.strokeStyle = "#ff0";
        ctx.lineWidth = 2;
        ctx.beginPath();
        ctx.arc(x, y, r + 4, 0, 2 * Math.PI);
        ctx.stroke();
      }
      if (options.fallen) {
        ctx.strokeStyle = "#ff0";
        ctx.beginPath();
        ctx.moveTo(x - r, y - r); ctx.lineTo(x + r, y + r);
        ctx.moveTo(x + r, y - r); ctx.lineTo(x - r, y + r);
        ctx.stroke();
      }
    }
    ctx.restore();
  }

  draw(frame, options = {}) {
    const ctx = this.canvas.getContext("2d");
    const s = this.scale;
    this.drawField(ctx);
    if (!frame) return;
    const robots = frame.robots || {};
    const show = Object.assign({beliefs: true, balls: true, links: true, hypotheses: true, teamBalls: true}, options);
    if (show.links) {
      for (const link of frame.links || []) {
        if (link.state === "idle") continue;
        const a = robots[link.from] && robots[link.from].truth, b = robots[link.to] && robots[link.to].truth;
        if (!a || !b) continue;
        ctx.strokeStyle = link.state === "lost" ? "#ff2020" : "#ffd21f";
        ctx.lineWidth = 3;
        ctx.beginPath();
        ctx.moveTo(...this.px(a.pose[0], a.pose[1]));
        ctx.lineTo(...this.px(b.pose[0], b.pose[1]));
        ctx.stroke();
      }
    }
    for (const [name, robot] of Object.entries(robots)) {
      const colour = TEAM_COLOURS[robot.team] || "#888";
      const belief = robot.belief;
      if (show.beliefs && belief && belief.pose) {
        if (robot.truth) {
          ctx.strokeStyle = "rgba(255,255,255,0.6)";
          ctx.lineWidth = 1;
          ctx.beginPath();
          ctx.moveTo(...this.px(robot.truth.pose[0], robot.truth.pose[1]));
          ctx.lineTo(...this.px(belief.pose[0], belief.pose[1]));
          ctx.stroke();
        }
        this.drawRobot(ctx, belief.pose, colour, robot.player, {ghost: true});
        if (belief.ellipse) this.drawEllipse(ctx, belief.pose, belief.ellipse, colour);
      }
      if (show.hypotheses && belief && belief.hypotheses) {
        for (const hypothesis of belief.hypotheses) this.drawHypothesis(ctx, hypothesis, colour);
      }
      if (show.balls && belief && belief.ball) {
        const [bx, by] = this.px(belief.ball[0], belief.ball[1]);
        ctx.strokeStyle = colour;
        ctx.lineWidth = 2;
        ctx.beginPath();
        ctx.arc(bx, by, Math.max(4, 60 * s), 0, 2 * Math.PI);
        ctx.stroke();
      }
    }
    if (show.teamBalls) {
      for (const [team, teamBall] of Object.entries(frame.team_balls || {})) {
        this.drawTeamBall(ctx, teamBall.ball, TEAM_COLOURS[team] || "#888");
      }
    }
    for (const [name, robot] of Object.entries(robots)) {
      if (!robot.truth) continue;
      this.drawRobot(ctx, robot.truth.pose, TEAM_COLOURS[robot.team] || "#888", robot.player,
                     {selected: name === this.selected, fallen: robot.truth.fallen});
    }
    if (frame.ball) {
      const [bx, by] = this.px(frame.ball[0], frame.ball[1]);
      ctx.fillStyle = "#ff8c00";
      ctx.strokeStyle = "#000";
      ctx.lineWidth = 1;
      ctx.beginPath();
      ctx.arc(bx, by, Math.max(4, 50 * s), 0, 2 * Math.PI);
      ctx.fill();
      ctx.stroke();
    }
  }
}
