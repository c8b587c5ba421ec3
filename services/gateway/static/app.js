// The operator page: live cameras (MJPEG <img>), SSE events, status polling, controls.
// Plain browser JavaScript, no build step, no external resources.
"use strict";

const QUICK = ["put ball upward", "put ball downward", "pick ball upward", "pick ball downward"];
const PHASES = ["pick", "move", "place"];
const COLORS = ["#58a6ff", "#3fb950", "#d29922", "#f85149", "#bc8cff"];
const JOINTS = ["joint1", "joint2", "joint3", "joint4", "gripper"];
const HISTORY_S = 10;
const $ = (id) => document.getElementById(id);
const samples = [];

function say(text, error = false) {
  $("message").textContent = text;
  $("message").className = error ? "error" : "";
}

async function post(path, body) {
  const headers = { "Content-Type": "application/json" };
  const token = $("token").value || localStorage.getItem("bivla-token") || "";
  if (token) headers.Authorization = "Bearer " + token;
  const reply = await fetch(path, { method: "POST", headers, body: JSON.stringify(body || {}) });
  const data = await reply.json().catch(() => ({}));
  if (!reply.ok) {
    const detail = Array.isArray(data.detail) ? data.detail.map((d) => d.msg).join("; ") : data.detail;
    throw new Error(`${reply.status}: ${detail || reply.statusText}`);
  }
  return data;
}

async function act(label, path, body) {
  try {
    const data = await post(path, body);
    say(`${label}: ok`);
    return data;
  } catch (err) {
    say(`${label}: ${err.message}`, true);
    return null;
  }
}

function episodeBody(instruction) {
  const body = {
    task: $("task").value, condition: $("condition").value,
    seed: Number($("seed").value) || 0, mode: $("run-mode").value,
  };
  if (instruction) body.instruction = instruction;
  return body;
}

// A quick button picks the scene its words describe and starts an episode with them.
function quick(text) {
  $("text").value = text;
  const [verb, , direction] = text.split(" ");
  $("condition").value = direction.startsWith("up") ? "up" : "down";
  if (verb === "put") $("task").value = "two-target";
  else if ($("task").value === "two-target") $("task").value = "two-source";
  resetPhases();
  act(`"${text}"`, "/episodes", episodeBody(text));
}

function resetPhases() {
  document.querySelectorAll("#phases li").forEach((li) => (li.className = ""));
  $("phase").textContent = "-";
  $("outcome").textContent = "-";
  $("outcome").className = "value";
}

function showPhase(phase) {
  const reached = PHASES.indexOf(phase);
  document.querySelectorAll("#phases li").forEach((li, i) => {
    li.className = i < reached ? "done" : i === reached ? "now" : "";
  });
  $("phase").textContent = phase || "-";
}

function showOutcome(outcome) {
  $("outcome").textContent = outcome || "-";
  $("outcome").className = "value " + (outcome === "success" ? "success" : outcome ? "bad" : "");
  if (outcome === "success") document.querySelectorAll("#phases li").forEach((li) => (li.className = "done"));
}

function log(kind, data) {
  const li = document.createElement("li");
  const extra = data.phase || data.outcome || data.mode || data.reason || "";
  li.textContent = `${new Date(data.wall_time * 1000).toLocaleTimeString()} ${kind} ${extra}`;
  $("log").prepend(li);
  while ($("log").children.length > 40) $("log").lastChild.remove();
}

function onEvent(kind, data) {
  log(kind, data);
  if (kind === "phase") showPhase(data.phase);
  else if (kind === "episode_started") { resetPhases(); $("phase").textContent = "started"; }
  else if (kind === "episode_ended") showOutcome(data.outcome);
  else if (kind === "mode_changed") $("mode").textContent = data.mode;
  else if (kind === "instruction") $("instruction").textContent = data.reason;
}

function listen() {
  const source = new EventSource("/events?joints=true");
  const kinds = ["reset", "episode_started", "phase", "episode_ended", "mode_changed",
                 "fault", "fault_cleared", "watchdog", "instruction"];
  kinds.forEach((kind) => source.addEventListener(kind, (e) => onEvent(kind, JSON.parse(e.data))));
  source.addEventListener("joints", (e) => {
    const s = JSON.parse(e.data);
    samples.push(s);
    while (samples.length && samples[0].time < s.time - HISTORY_S) samples.shift();
    if (samples.length && samples[0].time > s.time) samples.length = 0; // a reset rewound time
  });
}

function drawPlot() {
  const canvas = $("joints");
  const ctx = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height;
  ctx.clearRect(0, 0, w, h);
  ctx.strokeStyle = "#2d3844";
  ctx.beginPath(); ctx.moveTo(0, h / 2); ctx.lineTo(w, h / 2); ctx.stroke();
  if (samples.length > 1) {
    const t1 = samples[samples.length - 1].time, t0 = t1 - HISTORY_S;
    for (let j = 0; j < JOINTS.length; j++) {
      ctx.strokeStyle = COLORS[j];
      ctx.beginPath();
      samples.forEach((s, i) => {
        const scale = j === 4 ? 40 : 1.0; // gripper travels in metres
        const x = ((s.time - t0) / HISTORY_S) * w, y = h / 2 - (s.follower[j] * scale * h) / 6.4;
        if (i === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
      });
      ctx.stroke();
    }
  }
  requestAnimationFrame(drawPlot);
}

function showStatus(status) {
  $("services").replaceChildren(...Object.entries(status.services).map(([name, s]) => {
    const li = document.createElement("li");
    li.textContent = name;
    li.className = s.alive ? (s.stalled ? "stalled" : "up") : "";
    li.title = s.alive ? `${s.instances} up, state ${s.state}` : "down";
    return li;
  }));
  const robot = status.robot;
  if (!robot) { $("mode").textContent = "robot unreachable"; return; }
  $("mode").textContent = robot.mode + (robot.fault_reason ? ` (${robot.fault_reason})` : "");
  $("scene").textContent = `${robot.task} / ${robot.condition} / seed ${robot.seed}`;
  $("instruction").textContent = robot.instruction || "-";
  if (robot.episode && robot.phase) showPhase(robot.phase);
  if (!robot.episode && robot.last_outcome && $("outcome").textContent === "-") showOutcome(robot.last_outcome);
}

async function poll() {
  try {
    const reply = await fetch("/status");
    if (reply.ok) showStatus(await reply.json());
  } catch (err) {
    $("mode").textContent = "gateway unreachable";
  }
  setTimeout(poll, 1000);
}

function wire() {
  QUICK.forEach((text) => {
    const button = document.createElement("button");
    button.type = "button";
    button.textContent = text;
    button.addEventListener("click", () => quick(text));
    $("quick").append(button);
  });
  $("legend").replaceChildren(...JOINTS.map((name, j) => {
    const span = document.createElement("span");
    span.textContent = name;
    span.style.color = COLORS[j];
    return span;
  }));
  $("instruct").addEventListener("submit", (e) => {
    e.preventDefault();
    act("instruction", "/instructions", { text: $("text").value });
  });
  $("episode").addEventListener("submit", (e) => {
    e.preventDefault();
    resetPhases();
    act("start", "/episodes", episodeBody($("text").value.trim() || null));
  });
  $("stop").addEventListener("click", () => act("stop", "/episodes/stop"));
  $("estop").addEventListener("click", () => act("e-stop", "/estop"));
  $("clear").addEventListener("click", () => act("clear fault", "/faults/clear"));
  $("token").value = localStorage.getItem("bivla-token") || "";
  $("token").addEventListener("change", () => localStorage.setItem("bivla-token", $("token").value));
}

wire();
listen();
poll();
requestAnimationFrame(drawPlot);
