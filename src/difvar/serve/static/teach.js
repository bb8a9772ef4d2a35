// The Teach page: drive the simulated camera (or pick a photo), record, list and delete pairs.
"use strict";

const el = (id) => document.getElementById(id);
let worldId = null, photo = null, mode = "world";
const ARROWS = { stay: "● stay", nearer: "↘ nearer", farther: "↖ farther", "up the row": "↗ up the row", "down the row": "↙ down the row" };

async function openWorld() {
  const w = await api("/worlds", { method: "POST", headers: { "Content-Type": "application/json" },
                                   body: JSON.stringify({ domain: el("domain").value }) });
  worldId = w.id;
  const pad = el("pad");
  pad.innerHTML = "";
  w.actions.forEach((name, i) => {
    const b = document.createElement("button");
    b.textContent = ARROWS[name] || name;
    b.dataset.action = i;
    b.title = name;
    b.onclick = () => step(i);
    pad.appendChild(b);
  });
  show(await api("/worlds/" + worldId));
}

function show(frame) { el("view").src = frame.frame; }

async function step(i) {
  try {
    show(await api(`/worlds/${worldId}/step`, { method: "POST", headers: { "Content-Type": "application/json" },
                                                body: JSON.stringify({ action: i }) }));
  } catch (e) { say(el("msg"), e.message, "error"); }
}

function setMode(m) {
  mode = m;
  el("src-world").classList.toggle("on", m === "world");
  el("src-photo").classList.toggle("on", m === "photo");
  el("world-controls").hidden = m !== "world";
  el("photo-controls").hidden = m !== "photo";
  if (m === "world" && worldId) api("/worlds/" + worldId).then(show);
  if (m === "photo") el("view").src = photo ? URL.createObjectURL(photo) : "";
}

async function savePair(blob) {
  const form = new FormData();
  if (mode === "photo") {
    if (!photo) { say(el("msg"), "pick a photo first", "error"); return; }
    form.append("image", photo, "photo");
  } else {
    form.append("world", worldId);
  }
  if (blob) form.append("audio", blob, "recording"); else form.append("nothing", "true");
  say(el("msg"), "saving…");
  try {
    const r = await api("/pairs", { method: "POST", body: form });
    say(el("msg"), `saved (${r.count} pairs so far)`, "good");
  } catch (e) { say(el("msg"), "not saved: " + e.message, "error"); }
  await listPairs();
}

async function listPairs() {
  const p = await api("/pairs");
  el("pairs-summary").textContent = `${p.count} in all, ${p.nothing} of nothing`;
  const box = el("pairs");
  box.innerHTML = "";
  p.pairs.slice().reverse().forEach((pair) => {
    const d = document.createElement("div");
    d.className = "pair";
    d.dataset.name = pair.name;
    d.innerHTML = `<img alt="view" src="${pair.image_url}">` +
      (pair.nothing ? `<span class="nothing">nothing here</span>` : `<audio controls preload="none" src="${pair.sound_url}"></audio>`) +
      `<button class="del danger">Delete</button>`;
    d.querySelector(".del").onclick = async () => {
      try { await api("/pairs/" + pair.name, { method: "DELETE" }); } catch (e) { say(el("msg"), e.message, "error"); }
      await listPairs();
    };
    box.appendChild(d);
  });
  refreshCount();
}

document.addEventListener("DOMContentLoaded", async () => {
  el("src-world").onclick = () => setMode("world");
  el("src-photo").onclick = () => setMode("photo");
  el("photo").onchange = (e) => { photo = e.target.files[0] || null; setMode("photo"); };
  el("new-scene").onclick = async () => show(await api(`/worlds/${worldId}/reset`, { method: "POST" }));
  el("domain").onchange = openWorld;
  el("nothing").onclick = () => savePair(null);
  holdToRecord(el("record"), (blob, secs) => {
    if (secs < 0.3) { say(el("msg"), "hold the button while you speak", "error"); return; }
    savePair(blob);
  }, (m) => say(el("msg"), m, "error"));
  try { await openWorld(); } catch (e) { say(el("msg"), e.message, "error"); }
  await listPairs();
  document.body.dataset.ready = "1";
});
