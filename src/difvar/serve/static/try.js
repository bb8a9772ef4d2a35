// The Try page: record a command, then watch the robot carry it out (server-sent frames).
"use strict";

const el = (id) => document.getElementById(id);
let source = null;

async function loadRuns() {
  const r = await api("/runs");
  const sel = el("run");
  sel.innerHTML = "";
  r.runs.forEach((run, i) => {
    const o = document.createElement("option");
    o.value = run.id;
    o.textContent = run.id === "original" ? "the robot as trained" : `fine-tuned (${run.id})`;
    if (run.id === r.active) o.selected = true;
    sel.appendChild(o);
  });
}

async function command(blob) {
  if (source) source.close();
  el("result").textContent = "";
  el("result").className = "result";
  const form = new FormData();
  form.append("audio", blob, "command");
  form.append("run", el("run").value);
  let goal;
  try { goal = await api("/goal", { method: "POST", body: form }); }
  catch (e) { say(el("msg"), e.message, "error"); return; }
  say(el("heard"), goal.intent ? `The robot understood: “${goal.intent}”` : "The robot heard no command");
  say(el("msg"), "the robot is moving…");
  const q = new URLSearchParams({ goal_id: goal.goal_id, domain: el("tdomain").value });
  if (el("wanted").value !== "") q.set("wanted", el("wanted").value);
  source = new EventSource("/api/v1/try/events?" + q.toString());
  source.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.frame) { el("frame").src = m.frame; el("step").textContent = `· step ${m.t}`; }
    if (m.done) {
      source.close();
      source = null;
      say(el("msg"), "");
      const where = m.ended_at === "nothing" ? "nowhere in particular" : `at the ${m.ended_at}`;
      if (m.success === null) el("result").textContent = `It stopped ${where}.`;
      else {
        el("result").textContent = (m.success ? "Success! " : "Not quite. ") + `It stopped ${where}.`;
        el("result").className = "result " + (m.success ? "good" : "error");
      }
      el("result").dataset.done = "1";
    }
  };
  source.onerror = () => { if (source) { source.close(); source = null; say(el("msg"), "the try stopped: lost the server", "error"); } };
}

document.addEventListener("DOMContentLoaded", async () => {
  const h = await api("/health");
  h.intents.forEach((name, i) => {
    const o = document.createElement("option");
    o.value = i; o.textContent = name;
    el("wanted").appendChild(o);
  });
  await loadRuns();
  holdToRecord(el("record"), (blob, secs) => {
    if (secs < 0.3) { say(el("msg"), "hold the button while you speak", "error"); return; }
    command(blob);
  }, (m) => say(el("msg"), m, "error"));
  document.body.dataset.ready = "1";
});
