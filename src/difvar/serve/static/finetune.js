// The Fine-tune page: start a job, follow every job live (server-sent events), cancel, use.
"use strict";

const el = (id) => document.getElementById(id);
const pct = (x) => (x === null || x === undefined) ? "–" : `${Math.round(100 * x)} %`;
let active = "original";

function options() {
  const num = (id) => parseInt(el(id).value, 10);
  // A new voice in a known place: only the hearing learns, the policy is kept (no practice).
  const voice = el("fwhat").value === "voice";
  return { rl_steps: voice ? 0 : num("rl_steps"), rep_epochs: num("rep_epochs"),
           old_pairs: num("old_pairs"), n_envs: num("n_envs"), eval_episodes: num("eval_episodes"),
           domain: voice ? "original" : el("fdomain").value,
           train_branches: voice ? "sound" : "both" };
}

function when(t) { return t ? new Date(t * 1000).toLocaleString() : ""; }

function render(jobs) {
  const box = el("jobs");
  if (!jobs.length) { box.innerHTML = `<span class="count">no fine-tuning yet</span>`; return; }
  box.innerHTML = "";
  jobs.slice().reverse().forEach((j) => {
    const p = j.progress || {};
    const d = document.createElement("div");
    d.className = "job";
    d.dataset.id = j.id;
    d.dataset.status = j.status;
    const frac = j.status === "done" ? 1 : (p.fraction || 0);
    let html = `<div><span class="status ${j.status}">${j.status}</span> · ${j.pairs} pairs · started ${when(j.created)}</div>`;
    if (j.status === "queued") html += `<div class="count">waiting for ${j.position || 0} job(s) before it</div>`;
    if (j.status === "running" || j.status === "done") html += `<div class="bar"><div style="width:${Math.round(frac * 100)}%"></div></div>`;
    if (j.status === "running") html += `<div class="phase">${p.message || "starting"} · ${pct(frac)}</div>`;
    if (p.before || p.after) {
      html += `<div class="result">Success: <span class="before">${pct(p.before && p.before.success_rate)}</span> before → ` +
              `<span class="after">${pct(p.after && p.after.success_rate)}</span> after</div>`;
    }
    if (j.status === "failed") html += `<div class="msg error">It stopped: ${j.error || p.error || "unknown reason"}</div>`;
    if (j.status === "queued" || j.status === "running") html += `<button class="cancel danger">Cancel</button>`;
    if (j.status === "done") {
      html += active === j.id ? `<div class="msg good">this robot is in use</div>`
                              : `<button class="use primary">Use this robot</button>`;
    }
    d.innerHTML = html;
    const c = d.querySelector(".cancel");
    if (c) c.onclick = async () => {
      try { await api(`/jobs/${j.id}/cancel`, { method: "POST" }); } catch (e) { say(el("msg"), e.message, "error"); }
    };
    const u = d.querySelector(".use");
    if (u) u.onclick = async () => {
      try { active = (await api("/runs/active", { method: "POST", headers: { "Content-Type": "application/json" },
                                                  body: JSON.stringify({ run: j.id }) })).active;
            render(jobs); } catch (e) { say(el("msg"), e.message, "error"); }
    };
    box.appendChild(d);
  });
}

function follow() {
  const src = new EventSource("/api/v1/jobs/events");
  src.onmessage = (ev) => render(JSON.parse(ev.data).jobs);
  src.onerror = () => { say(el("msg"), "lost the connection to the server; retrying…"); };
  src.onopen = () => { if (el("msg").textContent.startsWith("lost")) say(el("msg"), ""); };
}

document.addEventListener("DOMContentLoaded", async () => {
  const p = await api("/pairs");
  el("npairs").textContent = p.count;
  active = (await api("/runs")).active;
  el("fwhat").onchange = () => {  // hearing only: nothing to practise, in the place it knows
    const voice = el("fwhat").value === "voice";
    ["rl_steps", "n_envs", "fdomain"].forEach((id) => { el(id).disabled = voice; });
  };
  el("start").onclick = async () => {
    try {
      await api("/jobs", { method: "POST", headers: { "Content-Type": "application/json" },
                           body: JSON.stringify(options()) });
      say(el("msg"), "started: follow it on the right", "good");
    } catch (e) { say(el("msg"), e.message, "error"); }
  };
  render((await api("/jobs")).jobs);
  follow();
  document.body.dataset.ready = "1";
});
