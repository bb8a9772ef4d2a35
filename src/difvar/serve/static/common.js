// difvar serve: helpers shared by the pages (API calls, the pair counter, hold-to-record).
"use strict";

async function api(path, options = {}) {
  const res = await fetch("/api/v1" + path, options);
  let body = null;
  try { body = await res.json(); } catch (e) { body = null; }
  if (!res.ok) {
    const detail = body && body.detail ? body.detail : `the server answered ${res.status}`;
    throw new Error(typeof detail === "string" ? detail : JSON.stringify(detail));
  }
  return body;
}

function say(el, text, kind = "") {
  el.textContent = text;
  el.className = "msg" + (kind ? " " + kind : "");
}

async function refreshCount() {
  const el = document.getElementById("pair-count");
  if (!el) return;
  try {
    const p = await api("/pairs");
    el.textContent = `${p.count} pair${p.count === 1 ? "" : "s"} taught`;
  } catch (e) { el.textContent = ""; }
}

// Hold-to-record: press (mouse, touch or space bar) opens the microphone, release closes it.
// onDone(blob, seconds) gets the recording as the browser makes it (webm/opus in Chrome).
// The raw sound is asked for (no gain control, noise suppression or echo cancellation): the
// robot learned from plain recordings. The server cuts the silence before and after.
const MIC = { audio: { autoGainControl: false, noiseSuppression: false, echoCancellation: false } };

function holdToRecord(button, onDone, onError) {
  let stream = null, rec = null, chunks = [], t0 = 0, opening = false, released = false;
  async function start() {
    if (rec || opening) return;
    opening = true; released = false;
    try {
      stream = await navigator.mediaDevices.getUserMedia(MIC);
    } catch (e) { opening = false; onError("the microphone is not available: " + e.message); return; }
    opening = false;
    const type = MediaRecorder.isTypeSupported("audio/webm;codecs=opus") ? "audio/webm;codecs=opus" : "";
    rec = new MediaRecorder(stream, type ? { mimeType: type } : {});
    chunks = [];
    rec.ondataavailable = (ev) => { if (ev.data.size) chunks.push(ev.data); };
    rec.onstop = () => {
      stream.getTracks().forEach((t) => t.stop());
      const blob = new Blob(chunks, { type: rec.mimeType || "audio/webm" });
      const secs = (performance.now() - t0) / 1000;
      rec = null;
      button.classList.remove("recording");
      button.dataset.label && (button.textContent = button.dataset.label);
      onDone(blob, secs);
    };
    t0 = performance.now();
    rec.start();
    button.classList.add("recording");
    button.dataset.label = button.textContent;
    button.textContent = "Recording… release when done";
    if (released) stop();  // let go while the microphone was opening
  }
  function stop() { released = true; if (rec && rec.state === "recording") rec.stop(); }
  button.addEventListener("pointerdown", (e) => { e.preventDefault(); start(); });
  button.addEventListener("pointerup", stop);
  button.addEventListener("pointerleave", stop);
  button.addEventListener("keydown", (e) => { if (e.code === "Space" && !e.repeat) { e.preventDefault(); start(); } });
  button.addEventListener("keyup", (e) => { if (e.code === "Space") { e.preventDefault(); stop(); } });
}

document.addEventListener("DOMContentLoaded", refreshCount);
