"""The HTTP API under ``/api/v1`` (what the pages call, and what a robot calls).

Robot: ``GET /health``, ``POST /goal`` (a recording -> goal id + nearest intent),
``POST /act`` (camera image + robot state + goal id [+ what the last action did] -> action,
v^I . v^S_g, empty view).
Pages: ``/pairs`` (list, add, delete, files), ``/worlds`` (a simulated camera driven by
buttons), ``/jobs`` (fine-tuning: submit, cancel, live events), ``/runs`` (which robot acts),
``/try/events`` (an episode towards a spoken goal, streamed frame by frame).
"""

from __future__ import annotations

import asyncio
import base64
import json
import math
import time
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, File, Form, Query, Request, UploadFile
from fastapi.responses import FileResponse, JSONResponse, StreamingResponse
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from difvar.audio.features import mfcc
from difvar.audio.words import add_heard_words
from difvar.serve.jobs import JobError
from difvar.serve.robot import png_bytes, try_episode
from difvar.serve.settings import JobOptions
from difvar.serve.state import ORIGINAL, Goal, ServeState
from difvar.serve.uploads import UploadError, decode_audio, decode_image

SSE_HEARTBEAT_S = 15.0
TRY_FRAME_S = 0.12  # pause between Try frames so a person can follow the robot
DOMAINS = ("original", "unseen")


def _read(upload: UploadFile | None, limit: int) -> bytes:
    """An uploaded part's bytes, reading at most ``limit + 1`` (the size check refuses more)."""
    if upload is None:
        return b""
    return upload.file.read(limit + 1)


def _domain(value: str) -> str:
    if value not in DOMAINS:
        raise UploadError(422, f"domain must be 'original' or 'unseen', not {value!r}")
    return value


def _robot_state(text: str, dim: int) -> np.ndarray:
    """Parse ``"0.1,-0.2"`` or ``"[0.1, -0.2]"`` into ``(dim,)`` float32."""
    try:
        values = json.loads(text) if text.strip().startswith("[") else text.split(",")
        arr = np.asarray([float(v) for v in values], np.float32)
    except (ValueError, TypeError) as exc:
        raise UploadError(422, f"robot state must be {dim} numbers like '0.1,-0.2'") from exc
    if arr.shape != (dim,) or not np.all(np.isfinite(arr)):
        raise UploadError(422, f"robot state must be {dim} finite numbers, got {len(arr)}")
    return np.clip(arr, -1.0, 1.0)


EFFECTS = {"changed": 1.0, "+1": 1.0, "1": 1.0, "nothing": -1.0, "-1": -1.0, "0": 0.0}


def _effect(text: str) -> float | None:
    """``/act``'s ``effect`` field -> +1, -1, 0 or ``None`` (not reported)."""
    key = text.strip().lower()
    if not key:
        return None
    if key not in EFFECTS:
        raise UploadError(422, f"effect must be 'changed' or 'nothing' (or +1 / -1), not {text!r}")
    return EFFECTS[key]


class StepBody(BaseModel):
    action: int = Field(ge=0)


class WorldBody(BaseModel):
    domain: str = "unseen"


class ActiveBody(BaseModel):
    run: str


def build_router(state: ServeState) -> APIRouter:
    """All ``/api/v1`` routes over one :class:`ServeState`."""
    api = APIRouter(prefix="/api/v1")
    cfg = state.cfg
    limit = cfg.max_upload_bytes

    # ------------------------------------------------------------------ robot API
    @api.get("/health")
    def health() -> dict[str, Any]:
        """Liveness and what this robot is: env, intents, image size, robot state size."""
        running = [j["id"] for j in state.jobs.list() if j["status"] == "running"]
        return {
            "status": "ok",
            "run": str(state.run),
            "active_run": state.active,
            "env": state.rl.env,
            "sounds": state.rl.sounds,
            "intents": state.robot(ORIGINAL).intent_names,
            "actions": state.actions,
            "image_size": state.rl.image_size,
            "robot_dim": state.robot(ORIGINAL).robot_dim,
            "reads_effect": state.robot(ORIGINAL).reads_effect,
            "masks_failed_actions": state.robot(ORIGINAL).mask_failed_actions,
            "masks_tried_actions": state.robot(ORIGINAL).mask_tried_actions,
            "pairs": len(state.store.list()),
            "running_job": running[0] if running else None,
        }

    @api.post("/goal")
    def goal(
        audio: Annotated[UploadFile, File(description="a recording of the command")],
        run: Annotated[str | None, Form(description="robot to use (default: active)")] = None,
    ) -> dict[str, Any]:
        """A spoken command -> a goal id for ``/act``, and the intent it is closest to. A goal
        is one episode: a policy that remembers views remembers those its ``/act`` calls sent."""
        run_id = run or state.active
        robot = state.robot(run_id)
        y = decode_audio(_read(audio, limit), state.mfcc, cfg)
        sound = add_heard_words(
            mfcc(y, state.mfcc), y, robot.word_bins, state.mfcc.sample_rate, robot.hearing_lm
        )
        v, intent, sim = robot.goal(sound)
        goal_id = state.add_goal(Goal(run_id, v, intent, sim, robot.new_memory()))
        return {
            "goal_id": goal_id,
            "run": run_id,
            "intent": robot.intent_names[intent] if intent >= 0 else None,
            "intent_id": intent,
            "similarity": sim,
        }

    @api.post("/act")
    async def act(
        image: Annotated[UploadFile, File(description="camera image, any size (PNG, JPEG)")],
        goal_id: Annotated[str, Form(description="from POST /goal")],
        robot: Annotated[str, Form(description="robot state M_t, e.g. '0.1,-0.2'")] = "",
        effect: Annotated[
            str,
            Form(
                description="what the previous action of this goal did: 'changed' (+1) or "
                "'nothing' (-1); leave out on the first call. An action that did nothing is not "
                "answered again until something changes; a run trained with action_feedback "
                "needs it on every call after the first"
            ),
        ] = "",
    ) -> JSONResponse:
        """One step: the action for this view, v^I . v^S_g, and whether the view is empty.

        Runs on the event loop, not in a worker thread: the ~1-2 ms of work is shorter than a
        thread hand-off under load, and one process serialises it on the GIL either way.
        """
        g = state.goal(goal_id)
        r = state.robot(g.run)
        img = decode_image(await image.read(limit + 1), r.image_size, cfg)
        m = _robot_state(robot, r.robot_dim) if robot else np.zeros(r.robot_dim, np.float32)
        try:
            a = r.act(img, m, g.v, g.memory, _effect(effect))
        except ValueError as exc:
            raise UploadError(422, str(exc)) from exc
        name = state.actions[a.action] if a.action < len(state.actions) else str(a.action)
        body = {
            "action": a.action,
            "action_name": name,
            "similarity": a.similarity,
            "empty": a.empty,
        }
        return JSONResponse(body)  # already plain JSON types: skip FastAPI's encoder

    # ------------------------------------------------------------------ pairs
    def pair_json(p: Any) -> dict[str, Any]:
        return {
            "name": p.name,
            "created": p.created,
            "nothing": p.nothing,
            "image_url": f"/api/v1/pairs/{p.name}/image",
            "sound_url": f"/api/v1/pairs/{p.name}/sound",
        }

    @api.get("/pairs")
    def list_pairs() -> dict[str, Any]:
        """The pairs taught so far, oldest first."""
        pairs = state.store.list()
        return {
            "count": len(pairs),
            "nothing": sum(p.nothing for p in pairs),
            "pairs": [pair_json(p) for p in pairs],
        }

    @api.post("/pairs", status_code=201)
    def add_pair(
        audio: Annotated[UploadFile | None, File(description="what you said")] = None,
        image: Annotated[UploadFile | None, File(description="a photo of the view")] = None,
        world: Annotated[str | None, Form(description="or: the simulated view's id")] = None,
        nothing: Annotated[bool, Form(description="nothing here: a silent pair")] = False,
    ) -> dict[str, Any]:
        """Save one (view, recording) pair as ``NAME.png`` + ``NAME.wav``; the server names it."""
        if (image is None) == (world is None):
            raise UploadError(422, "send either a photo ('image') or a simulated view ('world')")
        if nothing and audio is not None:
            raise UploadError(422, "a 'nothing here' pair has no recording; send one or the other")
        if not nothing and audio is None:
            raise UploadError(422, "record what you say about the view, or press 'nothing here'")
        sound = None if nothing else decode_audio(_read(audio, limit), state.mfcc, cfg)
        if image is not None:
            view = decode_image(_read(image, limit), state.rl.image_size, cfg)
        else:
            w = state.world(str(world))
            with w.lock:
                view = w.view().copy()
        name = state.store.add(view, sound, cfg.silent_seconds)
        return {"name": name, "count": len(state.store.list())}

    @api.delete("/pairs/{name}")
    def delete_pair(name: str) -> dict[str, Any]:
        """Delete one pair."""
        if not state.store.delete(name):
            raise JobError(404, f"no pair {name!r}")
        return {"deleted": name, "count": len(state.store.list())}

    @api.get("/pairs/{name}/{kind}")
    def pair_file(name: str, kind: str) -> FileResponse:
        """A pair's image (``image``, PNG) or recording (``sound``, wav)."""
        path = state.store.path(name, kind)
        if path is None:
            raise JobError(404, f"no pair file {name!r}/{kind!r}")
        media = "image/png" if kind == "image" else "audio/wav"
        return FileResponse(path, media_type=media, headers={"Cache-Control": "no-store"})

    # ------------------------------------------------------------------ worlds
    @api.post("/worlds", status_code=201)
    def new_world(body: WorldBody) -> dict[str, Any]:
        """Open a simulated view of the run's world (``domain``: original or unseen)."""
        world_id = state.new_world(_domain(body.domain))
        return {"id": world_id, "actions": state.actions, "domain": body.domain}

    def world_frame(world_id: str) -> dict[str, Any]:
        w = state.world(world_id)
        with w.lock:
            png = png_bytes(w.display(cfg.display_size))
        return {"id": world_id, "frame": "data:image/png;base64," + base64.b64encode(png).decode()}

    @api.get("/worlds/{world_id}")
    def get_world(world_id: str) -> dict[str, Any]:
        """The current camera frame (a PNG data URL)."""
        return world_frame(world_id)

    @api.post("/worlds/{world_id}/step")
    def step_world(world_id: str, body: StepBody) -> dict[str, Any]:
        """Move the robot by one action (the on-screen buttons)."""
        w = state.world(world_id)
        with w.lock:
            try:
                w.step(body.action)
            except ValueError as exc:
                raise UploadError(422, str(exc)) from exc
        return world_frame(world_id)

    @api.post("/worlds/{world_id}/reset")
    def reset_world(world_id: str) -> dict[str, Any]:
        """A new arrangement of the scene."""
        w = state.world(world_id)
        with w.lock:
            w.reset(seed=int(time.time_ns() % 2**31))
        return world_frame(world_id)

    # ------------------------------------------------------------------ jobs and runs
    @api.get("/jobs")
    def list_jobs() -> dict[str, Any]:
        return {"jobs": state.jobs.list()}

    @api.post("/jobs", status_code=201)
    def submit_job(options: JobOptions | None = None) -> dict[str, Any]:
        """Fine-tune on the pairs there are now (queued behind a running job)."""
        return state.jobs.submit(options or JobOptions())

    @api.get("/jobs/events")
    async def job_events(request: Request) -> StreamingResponse:
        """Server-sent events: the job list, each time it changes."""

        async def stream() -> Any:
            last, quiet = "", 0.0
            while not await request.is_disconnected():
                now = json.dumps({"jobs": await run_in_threadpool(state.jobs.list)})
                if now != last:
                    last, quiet = now, 0.0
                    yield f"data: {now}\n\n"
                elif quiet >= SSE_HEARTBEAT_S:
                    quiet = 0.0
                    yield ": keep-alive\n\n"
                await asyncio.sleep(cfg.job_poll_seconds)
                quiet += cfg.job_poll_seconds

        return StreamingResponse(stream(), media_type="text/event-stream")

    @api.get("/jobs/{job_id}")
    def get_job(job_id: str) -> dict[str, Any]:
        return state.jobs.get(job_id)

    @api.post("/jobs/{job_id}/cancel")
    def cancel_job(job_id: str) -> dict[str, Any]:
        return state.jobs.cancel(job_id)

    @api.get("/runs")
    def runs() -> dict[str, Any]:
        """The robots there are: the original run and each fine-tuned one; which one acts."""
        return {"runs": state.runs(), "active": state.active}

    @api.post("/runs/active")
    def set_active(body: ActiveBody) -> dict[str, Any]:
        """Choose the robot that ``/goal`` and ``/act`` use by default."""
        state.set_active(body.run)
        return {"active": state.active}

    # ------------------------------------------------------------------ try
    @api.get("/try/events")
    def try_events(
        goal_id: str,
        domain: str = "unseen",
        wanted: Annotated[int | None, Query(ge=0)] = None,
    ) -> StreamingResponse:
        """Server-sent events: one episode towards a goal from ``/goal``, frame by frame."""
        g = state.goal(goal_id)
        robot = state.robot(g.run)
        if wanted is not None and wanted >= len(robot.intent_names):
            raise UploadError(422, f"wanted must be an intent id below {len(robot.intent_names)}")
        seed = int(time.time_ns() % 2**31)
        episode = try_episode(
            robot, g.v, _domain(domain), seed, cfg.display_size, wanted, cfg.try_steps
        )

        def stream() -> Any:
            for item in episode:
                if "png" in item:
                    png = item.pop("png")
                    item["frame"] = "data:image/png;base64," + base64.b64encode(png).decode()
                    if item.get("similarity") is not None and not math.isfinite(item["similarity"]):
                        item["similarity"] = None
                yield f"data: {json.dumps(item)}\n\n"
                if not item.get("done"):
                    time.sleep(TRY_FRAME_S)

        return StreamingResponse(stream(), media_type="text/event-stream")

    return api
