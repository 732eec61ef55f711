// freekick view: draws the frames the server pushes over /ws (services/viewer/app.py).
"use strict";

const $ = (id) => document.getElementById(id);
const pitch = $("pitch");
const ctx = pitch.getContext("2d", { alpha: false });   // opaque: cheaper to composite
const MARGIN = 6;          // metres around the pitch (the goal cells reach x = 57.5)
const CELLS = buildCells(); // the 35 target cells of services/learning/cells.py
let geo = null, mode = null, frame = null, episode = null, dirty = false, panelsDirty = false, replay = null;
let background = null, backgroundKey = "";   // the pitch and the cell grid, drawn once
const eventLines = [];

function buildCells() {   // field cells k = 8c + r, then the three goal cells
  const out = [];
  for (let c = 0; c < 4; c++) for (let r = 0; r < 8; r++) {
    const x0 = 52.5 - 20 + 5 * c, y0 = -20 + 5 * r;
    out.push([x0, x0 + 5, y0, y0 + 5]);
  }
  for (let g = 0; g < 3; g++) { const y0 = -6.75 + 4.5 * g; out.push([52.5, 57.5, y0, y0 + 4.5]); }
  return out;
}

// ---- coordinates: metres (rcssserver: +x to the right goal, +y down the screen) -> canvas px
function view(canvas, x0, x1, y0, y1) {
  const s = Math.min(canvas.width / (x1 - x0), canvas.height / (y1 - y0));
  return { s, px: (x) => (x - x0) * s, py: (y) => (y - y0) * s };
}
function pitchView() {
  const hl = geo.pitch_length / 2, hw = geo.pitch_width / 2;
  return view(pitch, -hl - MARGIN, hl + MARGIN, -hw - MARGIN, hw + MARGIN);
}

function drawPitch(ctx, v) {
  const hl = geo.pitch_length / 2, hw = geo.pitch_width / 2;
  ctx.fillStyle = "#3b7a32"; ctx.fillRect(0, 0, pitch.width, pitch.height);
  ctx.strokeStyle = "#f0f0f0"; ctx.lineWidth = 2;
  const rect = (x0, y0, x1, y1) => ctx.strokeRect(v.px(x0), v.py(y0), (x1 - x0) * v.s, (y1 - y0) * v.s);
  rect(-hl, -hw, hl, hw);
  ctx.beginPath(); ctx.moveTo(v.px(0), v.py(-hw)); ctx.lineTo(v.px(0), v.py(hw)); ctx.stroke();
  ctx.beginPath(); ctx.arc(v.px(0), v.py(0), 9.15 * v.s, 0, 2 * Math.PI); ctx.stroke();
  for (const side of [-1, 1]) {
    const pa = geo.penalty_area_length, pw = geo.penalty_area_width / 2;
    const ga = geo.goal_area_length, gw = geo.goal_area_width / 2, gm = geo.goal_width / 2;
    const x = side * hl;
    rect(Math.min(x, x - side * pa), -pw, Math.max(x, x - side * pa), pw);
    rect(Math.min(x, x - side * ga), -gw, Math.max(x, x - side * ga), gw);
    ctx.fillStyle = "#f0f0f0";
    ctx.beginPath(); ctx.arc(v.px(x - side * 11), v.py(0), 2, 0, 2 * Math.PI); ctx.fill();
    ctx.strokeStyle = "#dddddd"; ctx.lineWidth = 3;
    rect(Math.min(x, x + side * 2.44), -gm, Math.max(x, x + side * 2.44), gm);
    ctx.strokeStyle = "#f0f0f0"; ctx.lineWidth = 2;
  }
}

function heat(p, pmax) {   // 0..1 -> transparent blue .. opaque yellow
  const t = pmax > 0 ? Math.min(1, p / pmax) : 0;
  const r = Math.round(40 + 215 * t), g = Math.round(60 + 170 * t), b = Math.round(200 - 170 * t);
  return `rgba(${r},${g},${b},${0.15 + 0.75 * t})`;
}

function drawCells(c, v, pi, chosen, outlinesOnly) {
  const pmax = pi ? Math.max(...pi) : 0;
  if (!outlinesOnly) CELLS.forEach(([x0, x1, y0, y1], k) => {
    if (pi) { c.fillStyle = heat(pi[k], pmax); c.fillRect(v.px(x0), v.py(y0), 5 * v.s, (y1 - y0) * v.s); }
    c.strokeStyle = "rgba(255,255,255,0.35)"; c.lineWidth = 1;
    c.strokeRect(v.px(x0), v.py(y0), 5 * v.s, (y1 - y0) * v.s);
  });
  for (const [k, colour] of chosen) {
    if (k === null || k === undefined || !CELLS[k]) continue;
    const [x0, x1, y0, y1] = CELLS[k];
    c.strokeStyle = colour; c.lineWidth = 3;
    c.strokeRect(v.px(x0) + 1.5, v.py(y0) + 1.5, (x1 - x0) * v.s - 3, (y1 - y0) * v.s - 3);
  }
}

const SIDE = { l: "#fadb2f", r: "#4f8fe0" };
const KICKER_C = "#ff4040", RECEIVER_C = "#40e0ff";

function drawPlayer(v, p) {
  const x = v.px(p.x), y = v.py(p.y), r = Math.max(5, 1.0 * v.s);
  const head = (p.body + p.neck) * Math.PI / 180, body = p.body * Math.PI / 180;
  if ($("show-cones").checked) {   // the monitor does not carry the view width: the normal width is drawn
    const half = geo.visible_angle_normal / 2 * Math.PI / 180, reach = 20 * v.s;
    ctx.fillStyle = "rgba(255,255,255,0.07)";
    ctx.beginPath(); ctx.moveTo(x, y); ctx.arc(x, y, reach, head - half, head + half); ctx.closePath(); ctx.fill();
  }
  ctx.fillStyle = p.goalie ? (p.side === "l" ? "#c08000" : "#2050a0") : (SIDE[p.side] || "#ccc");
  ctx.beginPath(); ctx.arc(x, y, r, 0, 2 * Math.PI); ctx.fill();
  ctx.strokeStyle = "#000"; ctx.lineWidth = 1.5; ctx.stroke();
  ctx.beginPath(); ctx.moveTo(x, y); ctx.lineTo(x + r * Math.cos(body), y + r * Math.sin(body));
  ctx.strokeStyle = "#000"; ctx.lineWidth = 2; ctx.stroke();
  ctx.beginPath(); ctx.moveTo(x, y); ctx.lineTo(x + 1.8 * r * Math.cos(head), y + 1.8 * r * Math.sin(head));
  ctx.strokeStyle = "rgba(255,255,255,0.8)"; ctx.lineWidth = 1; ctx.stroke();
  ctx.fillStyle = "#fff"; ctx.font = "bold 12px sans-serif"; ctx.textAlign = "center";
  ctx.fillText(`${p.side}${p.unum}${p.goalie ? "G" : ""}`, x, y - r - 4);
  const st = Math.max(0, Math.min(1, p.stamina / geo.stamina_max));
  ctx.fillStyle = "#000"; ctx.fillRect(x - r, y + r + 3, 2 * r, 4);
  ctx.fillStyle = st > 0.5 ? "#5fd35f" : st > 0.25 ? "#f0c040" : "#f04040";
  ctx.fillRect(x - r, y + r + 3, 2 * r * st, 4);
}

function drawFrame() {
  if (!geo) return;
  const v = pitchView();
  const key = `${pitch.width}x${pitch.height} ${$("show-cells").checked}`;
  if (!background || key !== backgroundKey) {
    background = document.createElement("canvas");
    background.width = pitch.width; background.height = pitch.height;
    const b = background.getContext("2d");
    drawPitch(b, v);
    if ($("show-cells").checked) drawCells(b, v, null, []);
    backgroundKey = key;
  }
  ctx.drawImage(background, 0, 0);
  if ($("show-cells").checked) {
    const cells = (episode && episode.last && episode.last.cells) || {};
    drawCells(ctx, v, null, [[cells.kicker, KICKER_C], [cells.receiver, RECEIVER_C]], true);
  }
  if (!frame || !frame.players) return;
  for (const p of frame.players) drawPlayer(v, p);
  const trail = frame.trail || [];
  if (trail.length > 1) {
    ctx.strokeStyle = "rgba(255,255,255,0.6)"; ctx.lineWidth = 2; ctx.beginPath();
    trail.forEach(([x, y], i) => (i ? ctx.lineTo(v.px(x), v.py(y)) : ctx.moveTo(v.px(x), v.py(y))));
    ctx.stroke();
  }
  const bx = v.px(frame.ball[0]), by = v.py(frame.ball[1]);
  ctx.fillStyle = "#fff"; ctx.beginPath(); ctx.arc(bx, by, Math.max(4, 0.6 * v.s), 0, 2 * Math.PI); ctx.fill();
  ctx.strokeStyle = "#000"; ctx.lineWidth = 1; ctx.stroke();
  pitch.dataset.cycle = String(frame.cycle);
  pitch.dataset.ball = `${bx.toFixed(1)},${by.toFixed(1)}`;
}

function drawPolicy(role, colour) {
  const c = $(`policy-${role}`), g = c.getContext("2d");
  const v = view(c, 30, 59, -22, 22);
  g.fillStyle = "#3b7a32"; g.fillRect(0, 0, c.width, c.height);
  g.strokeStyle = "#f0f0f0"; g.lineWidth = 1.5;
  const hw = geo.pitch_width / 2, pa = geo.penalty_area_length, pw = geo.penalty_area_width / 2, gm = geo.goal_width / 2;
  g.beginPath(); g.moveTo(v.px(52.5), v.py(-hw)); g.lineTo(v.px(52.5), v.py(hw)); g.stroke();
  g.strokeRect(v.px(52.5 - pa), v.py(-pw), pa * v.s, 2 * pw * v.s);
  g.strokeRect(v.px(52.5), v.py(-gm), 2.44 * v.s, 2 * gm * v.s);
  const src = shownEpisode();
  const pi = src && src.policy ? src.policy[role] || null : null;
  drawCells(g, v, pi, [[src && src.cells ? src.cells[role] : null, colour]]);
  // where everybody stood when the cells were chosen (else where they are now)
  const at = src && src.at_go ? Object.entries(src.at_go).map(([id, [x, y]]) => ({ id, x, y }))
    : (frame && frame.players ? frame.players : []);
  for (const p of at) {
    g.fillStyle = p.id === "ball" ? "#fff" : SIDE[p.id[0]] || "#ccc";
    g.beginPath(); g.arc(v.px(p.x), v.py(p.y), p.id === "ball" ? 2.5 : 3.5, 0, 2 * Math.PI); g.fill();
  }
  if (!pi) {
    g.fillStyle = "#fff"; g.font = "12px sans-serif"; g.textAlign = "left";
    g.fillText(mode === "replay" ? "no policy in a game log" : "policy after the learner's first report", 6, 14);
  }
}

// the heat maps show the last finished episode (its policy, its chosen cells, its outcome) once
// there is one, else the policy of the episode being played
function shownEpisode() {
  if (!episode) return null;
  const last = episode.last;
  if (last && last.policy && (last.policy.kicker || last.policy.receiver)) return last;
  return episode.current && episode.current.policy && (episode.current.policy.kicker || episode.current.policy.receiver)
    ? episode.current : last;
}

function showEpisode() {
  const cur = episode && episode.current;
  if (!cur || cur.ep === undefined || cur.ep === null) return;
  $("episode").className = "";
  $("episode").textContent = `episode ${cur.ep}` + (cur.exp ? ` (experiment ${cur.exp}, trial ${cur.trial})` : "") +
    `: ${cur.phase || ""}`;
  const last = episode.last;
  $("outcome").textContent = last
    ? `last episode ${last.ep}: ${last.outcome} (pass ${last.passed}, shot ${last.shot}, reward ${last.reward}); ` +
      `chosen cells: kicker ${last.cells.kicker ?? "?"}, receiver ${last.cells.receiver ?? "?"}` : "";
  const src = shownEpisode();
  $("policy-of").textContent = src ? `episode ${src.ep}` : "";
}

// drawing happens in an animation frame requested only when something new arrived (no idle
// 60 Hz loop: the browser's CPU is the run's CPU)
let scheduled = false;
function schedule() {
  if (!scheduled) { scheduled = true; requestAnimationFrame(render); }
}

function render() {
  scheduled = false;
  if (dirty) {
    dirty = false;
    drawFrame();
  }
  if (panelsDirty && geo) {   // once per episode, not per frame
    panelsDirty = false;
    drawPolicy("kicker", KICKER_C); drawPolicy("receiver", RECEIVER_C);
  }
}

// a text is set only when it changes: setting even the same text is a layout of the page
function setText(id, text) {
  const el = $(id);
  if (el.textContent !== text) el.textContent = text;
}

function onFrame(f) {
  frame = f;
  setText("cycle", String(f.cycle));
  setText("mode", f.mode);
  setText("score", `${f.score[0]} : ${f.score[1]}`);
  for (const e of f.events || []) {
    eventLines.unshift(`${f.cycle} ${e.type}${e.by ? " " + e.by : ""}`);
    if (eventLines.length > 30) eventLines.pop();
    $("events").textContent = eventLines.join("\n");
  }
  if (replay) {
    $("slider").value = String(f.index);
    $("play").textContent = f.playing ? "pause" : "play";
    replay.playing = !!f.playing;
  }
  dirty = true;
}

function status(text, error) {
  $("status").textContent = text;
  $("status").className = error ? "error" : "";
}

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  const send = (m) => ws.readyState === 1 && ws.send(JSON.stringify(m));
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    schedule();
    if (m.t === "hello") {
      geo = m.geometry; mode = m.mode;
      $("run").textContent = m.run || (m.follow ? `${m.follow}* (following)` : "-");
      if (m.mode === "replay") {
        replay = { playing: false };
        $("controls").hidden = false;
        $("slider").max = String(m.count - 1);
        $("seek-cycle").min = String(m.first_cycle); $("seek-cycle").max = String(m.last_cycle);
        status(`game log ${m.file}: cycles ${m.first_cycle}..${m.last_cycle} (${m.count} records)`);
        $("play").onclick = () => send({ cmd: replay.playing ? "pause" : "play" });
        $("back").onclick = () => send({ cmd: "step", n: -1 });
        $("fwd").onclick = () => send({ cmd: "step", n: 1 });
        $("slider").oninput = () => send({ cmd: "seek", index: Number($("slider").value) });
        $("seek-go").onclick = () => send({ cmd: "seek", cycle: Number($("seek-cycle").value) });
        $("seek-cycle").onkeydown = (e) => { if (e.key === "Enter") $("seek-go").onclick(); };
        $("speed").onchange = () => send({ cmd: "speed", value: Number($("speed").value) });
      } else {
        status(`watching ${m.run ? "run " + m.run : "the runs " + m.follow + "*"} on ${m.endpoint}`);
      }
      dirty = true; panelsDirty = true;
    } else if (m.t === "frame") {
      onFrame(m);
    } else if (m.t === "episode") {
      episode = m; showEpisode(); dirty = true; panelsDirty = true;
    } else if (m.t === "status") {
      if (m.run) $("run").textContent = m.run;
      status(m.text || `run ${m.run}: live`, /not shown up|no monitor data/.test(m.text || ""));
    }
  };
  // a hidden page (a background tab, a minimised window) is sent nothing, and while no open page is
  // visible the viewer asks the run for nothing
  const visibility = () => send({ cmd: document.hidden ? "hide" : "show" });
  ws.onopen = () => { if (document.hidden) visibility(); };
  document.addEventListener("visibilitychange", visibility);
  ws.onclose = () => { status("the viewer's server closed the connection (reload to retry)", true); };
  // leaving the page closes the socket at once (a page kept in the back-forward cache would keep it
  // open, and the run's monitor stream on)
  window.addEventListener("pagehide", () => ws.close());
}

for (const id of ["show-cells", "show-cones"]) $(id).onchange = () => { dirty = true; schedule(); };
connect();
