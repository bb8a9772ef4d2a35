"""``difvar serve`` over real loopback HTTP: the robot API, pair uploads, jobs, restarts.

The server is the real command in a subprocess (``serve_helpers.running_server``) on the
committed Row checkpoint, with the tiny test wordset.
"""

from __future__ import annotations

import hashlib
import io
import os
import signal
import socket
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
import soundfile as sf
from PIL import Image
from serve_helpers import (
    CHECKPOINT,
    TINY_JOB,
    corpus_clip,
    http,
    running_server,
    wait_job,
    wav_bytes,
    webm_opus,
)

from difvar.serve.pair_store import valid_name


@pytest.fixture(scope="module")
def server(wordset: Path, tmp_path_factory: pytest.TempPathFactory):
    root = tmp_path_factory.mktemp("serve-api")
    with running_server(root / "pairs", root / "state") as (base, _):
        yield base, root / "pairs"


def png_of(image: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image.transpose(1, 2, 0))).save(buf, format="PNG")
    return buf.getvalue()


def speech(wordset: Path, intent: str = "two") -> bytes:
    return corpus_clip(wordset, intent).read_bytes()


def files_in(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []


def test_goal_and_act_match_the_run_computed_here(server, wordset: Path) -> None:
    """/goal and /act give what the run's Dif-VAR and SB3 policy give on the same inputs."""
    import torch

    from difvar.audio.features import DEFAULT_MFCC, mfcc
    from difvar.serve.robot import Robot, World
    from difvar.serve.settings import ServeConfig
    from difvar.serve.uploads import decode_audio

    base, _ = server
    health = http.get(base + "/api/v1/health").json()
    assert health["env"] == "row" and health["image_size"] == 64 and len(health["intents"]) == 4
    robot = Robot(CHECKPOINT)
    clip = corpus_clip(wordset, "two")
    g = http.post(base + "/api/v1/goal", files={"audio": ("c.wav", clip.read_bytes())}).json()
    v, intent, sim = robot.goal(mfcc(decode_audio(clip.read_bytes(), DEFAULT_MFCC, ServeConfig())))
    assert g["intent_id"] == intent and g["similarity"] == pytest.approx(sim, abs=1e-5)
    world = World(robot.cfg, "unseen", seed=3)
    try:
        for _ in range(4):  # a few views along an episode, each checked against SB3's predict
            img, state = world.view(), world.obs["robot"]
            r = http.post(
                base + "/api/v1/act",
                files={"image": ("v.png", png_of(img))},
                data={"goal_id": g["goal_id"], "robot": ",".join(f"{x:.9g}" for x in state)},
            ).json()
            with torch.inference_mode():
                v_img = robot.rep.embed_images(torch.as_tensor(img[None])).numpy()
            obs = {"image": img[None], "robot": state[None], "v_image": v_img, "v_goal": v[None]}
            assert r["action"] == int(robot.ppo.predict(obs, deterministic=True)[0][0])
            assert r["similarity"] == pytest.approx(float(v_img[0] @ v), abs=1e-4)
            assert r["empty"] == (not v_img.any())
            world.step(r["action"])
    finally:
        world.close()


def test_browser_recordings_decode_like_the_wav(server, wordset: Path) -> None:
    """WebM/Opus (what Chrome records) and a late start (silence before the word) give the
    same goal intent as the clip itself; the stored pair is 16 kHz mono without that silence."""
    base, pairs = server
    for word in ("one", "three"):
        clip = corpus_clip(wordset, word)
        y, sr = sf.read(clip, dtype="float32")
        late = np.concatenate([np.zeros(sr // 2, np.float32), y, np.zeros(sr // 3, np.float32)])
        intents = [
            http.post(base + "/api/v1/goal", files={"audio": (n, data)}).json()["intent_id"]
            for n, data in (
                ("a.wav", clip.read_bytes()),
                ("a.webm", webm_opus(y, sr)),
                ("a.webm", webm_opus(late, sr)),
            )
        ]
        assert intents[0] == intents[1] == intents[2], (word, intents)
    world = http.post(base + "/api/v1/worlds", json={}).json()["id"]
    r = http.post(
        base + "/api/v1/pairs",
        files={"audio": ("a", webm_opus(late, sr))},
        data={"world": world},
    ).json()
    saved, rate = sf.read(pairs / f"{r['name']}.wav", dtype="float32")
    assert rate == 16000 and saved.ndim == 1
    assert len(y) * 0.7 < len(saved) < len(y) + sr // 4  # most of the 0.83 s of silence is gone
    http.delete(f"{base}/api/v1/pairs/{r['name']}")


def test_act_takes_any_image_size_and_refuses_bad_state(server, wordset: Path) -> None:
    base, _ = server
    g = http.post(base + "/api/v1/goal", files={"audio": ("c.wav", speech(wordset))}).json()
    photo = io.BytesIO()
    Image.new("RGB", (320, 200), (120, 90, 60)).save(photo, format="JPEG")
    r = http.post(
        base + "/api/v1/act",
        files={"image": ("p.jpg", photo.getvalue())},
        data={"goal_id": g["goal_id"], "robot": "[0.1, -0.2]"},
    )
    assert r.status_code == 200 and 0 <= r.json()["action"] < 5
    bad = http.post(
        base + "/api/v1/act",
        files={"image": ("p.jpg", photo.getvalue())},
        data={"goal_id": g["goal_id"], "robot": "1,2,3"},
    )
    assert bad.status_code == 422 and "2 finite numbers" in bad.json()["detail"]
    assert http.get(base + "/api/v1/health").json()["masks_failed_actions"] is True
    answers = []
    for effect in ("", "nothing", "nothing"):  # the same view; the robot says nothing changed
        r = http.post(
            base + "/api/v1/act",
            files={"image": ("p.jpg", photo.getvalue())},
            data={"goal_id": g["goal_id"], "robot": "0.1,-0.2", "effect": effect},
        )
        answers.append(r.json()["action"])
    # the first answer of this view tried once more above; a move that did nothing is not repeated
    if answers[1] != 0:  # 0 = stay, never masked
        assert answers[2] != answers[1]
    odd = http.post(
        base + "/api/v1/act",
        files={"image": ("p.jpg", photo.getvalue())},
        data={"goal_id": g["goal_id"], "effect": "maybe"},
    )
    assert odd.status_code == 422 and "'changed' or 'nothing'" in odd.json()["detail"]
    unknown = http.post(
        base + "/api/v1/act", files={"image": ("p.jpg", photo.getvalue())}, data={"goal_id": "x"}
    )
    assert unknown.status_code == 404


def test_bad_uploads_are_refused_and_nothing_is_written(server, wordset: Path) -> None:
    base, pairs = server
    world = http.post(base + "/api/v1/worlds", json={"domain": "original"}).json()["id"]
    before = files_in(pairs)
    silent = wav_bytes(np.zeros(16000, np.float32))
    cases = {
        "text as audio": ({"audio": ("a.wav", b"hello, I am not a sound" * 10)}, 415),
        "corrupt wav": ({"audio": ("a.wav", b"RIFF\x10\x00\x00\x00WAVEfmt garbage" * 4)}, 415),
        "empty": ({"audio": ("a.webm", b"")}, 400),
        "silent": ({"audio": ("a.wav", silent)}, 422),
        "too large": ({"audio": ("a.wav", b"\0" * (10 * 1024 * 1024 + 10))}, 413),
    }
    for what, (files, status) in cases.items():
        r = http.post(base + "/api/v1/pairs", files=files, data={"world": world})
        assert r.status_code == status, (what, r.text)
        assert r.json()["detail"] and "Traceback" not in r.text
    not_image = http.post(
        base + "/api/v1/pairs",
        files={"image": ("v.png", speech(wordset)), "audio": ("a.wav", speech(wordset))},
    )
    assert not_image.status_code == 415 and "picture" in not_image.json()["detail"]
    photo = io.BytesIO()
    Image.effect_noise((200, 200), 60).convert("RGB").save(photo, format="JPEG")
    truncated = http.post(
        base + "/api/v1/pairs",
        files={"image": ("v.jpg", photo.getvalue()[:3000]), "audio": ("a.wav", speech(wordset))},
    )
    assert truncated.status_code == 415, truncated.text
    both = http.post(
        base + "/api/v1/pairs",
        files={"audio": ("a.wav", speech(wordset))},
        data={"world": world, "nothing": "true"},
    )
    assert both.status_code == 422
    assert files_in(pairs) == before


def test_names_come_from_the_server_and_paths_cannot_escape(server, wordset: Path) -> None:
    base, pairs = server
    world = http.post(base + "/api/v1/worlds", json={}).json()["id"]
    r = http.post(
        base + "/api/v1/pairs",
        files={"audio": ("../../../evil.wav", speech(wordset))},
        data={"world": world},
    )
    assert r.status_code == 201 and valid_name(r.json()["name"])
    name = r.json()["name"]
    assert {f"{name}.png", f"{name}.wav"} <= set(files_in(pairs))
    assert not (pairs.parent / "evil.wav").exists() and not any(
        "evil" in f for f in files_in(pairs)
    )
    outside = pairs.parent / "secret.png"
    outside.write_bytes(b"keep me")
    for path in (
        "/api/v1/pairs/..%2Fsecret/image",
        "/api/v1/pairs/%2e%2e/image",
        f"/api/v1/pairs/{name}/..%2F..%2Fsecret",
    ):
        assert http.get(base + path).status_code == 404, path
    for name_part in ("..%2Fsecret", "..%2F..%2Fpairs%2F" + name, "%2e%2e"):
        code = http.delete(f"{base}/api/v1/pairs/{name_part}").status_code
        assert code in (404, 405), name_part  # 405: the decoded path matched a GET-only route
    assert outside.exists() and f"{name}.png" in files_in(pairs)
    assert outside.read_bytes() == b"keep me"
    img = http.get(f"{base}/api/v1/pairs/{name}/image")
    assert img.status_code == 200 and Image.open(io.BytesIO(img.content)).size == (64, 64)
    snd = http.get(f"{base}/api/v1/pairs/{name}/sound")
    y, sr = sf.read(io.BytesIO(snd.content))
    assert sr == 16000 and np.abs(y).max() > 0.01
    assert http.delete(f"{base}/api/v1/pairs/{name}").status_code == 200
    assert f"{name}.png" not in files_in(pairs) and f"{name}.wav" not in files_in(pairs)


def test_two_browsers_teaching_at_once_lose_no_pair(server, wordset: Path) -> None:
    base, pairs = server
    start = http.get(base + "/api/v1/pairs").json()["count"]
    worlds = [http.post(base + "/api/v1/worlds", json={}).json()["id"] for _ in range(2)]
    names: list[str] = []
    errors: list[str] = []

    def teach(world: str, n: int) -> None:
        with httpx.Client(base_url=base, timeout=60) as c:
            for i in range(n):
                files = {} if i % 3 == 0 else {"audio": ("a.wav", speech(wordset))}
                data = {"world": world, **({"nothing": "true"} if i % 3 == 0 else {})}
                r = c.post("/api/v1/pairs", files=files or None, data=data)
                (names.append(r.json()["name"]) if r.status_code == 201 else errors.append(r.text))

    threads = [threading.Thread(target=teach, args=(w, 6)) for w in worlds]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(set(names)) == 12
    listed = {p["name"] for p in http.get(base + "/api/v1/pairs").json()["pairs"]}
    assert set(names) <= listed and len(listed) == start + 12
    from difvar.representation.user_pairs import load_user_pairs

    user = load_user_pairs(pairs, 64)
    assert len(user) == start + 12 and int(user.empty.sum()) >= 4


def test_kill_9_mid_upload_keeps_every_completed_pair(wordset: Path, tmp_path: Path) -> None:
    """A server killed during an upload (and one killed between a pair's two renames)
    restarts with every completed pair and no half-written file; a running job survives."""
    from difvar.representation.user_pairs import load_user_pairs

    pairs, state = tmp_path / "pairs", tmp_path / "state"
    with running_server(pairs, state, stop_workers=False) as (base, proc):
        world = http.post(base + "/api/v1/worlds", json={}).json()["id"]
        done = [
            http.post(
                base + "/api/v1/pairs",
                files={"audio": ("a.wav", speech(wordset, w))},
                data={"world": world},
            ).json()["name"]
            for w in ("one", "two", "three")
        ]
        job = http.post(base + "/api/v1/jobs", json=TINY_JOB).json()
        body = b'--b\r\nContent-Disposition: form-data; name="audio"; filename="a.wav"\r\n\r\n'
        body += speech(wordset)
        port = int(base.rsplit(":", 1)[1])
        sock = socket.create_connection(("127.0.0.1", port))
        sock.sendall(
            b"POST /api/v1/pairs HTTP/1.1\r\nHost: x\r\n"
            b"Content-Type: multipart/form-data; boundary=b\r\n"
            + f"Content-Length: {len(body) * 2}\r\n\r\n".encode()
            + body[: len(body) // 2]
        )
        time.sleep(0.5)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        sock.close()
    # A writer killed between the two renames leaves a sound without its image, and temps.
    (pairs / "pair-20260101T000000-00000000deadbeef.wav").write_bytes(speech(wordset))
    (pairs / ".pair-20260101T000000-00000000deadbeef.png.x1.png").write_bytes(b"\x89PNG half")
    try:
        with running_server(pairs, state) as (base, _):
            listed = [p["name"] for p in http.get(base + "/api/v1/pairs").json()["pairs"]]
            assert listed == done
            assert sorted(os.listdir(pairs)) == sorted(
                [f"{n}.png" for n in done] + [f"{n}.wav" for n in done]
            )
            assert len(load_user_pairs(pairs, 64)) == 3
            after = wait_job(base, job["id"])
            assert after["status"] == "done", after
            runs = http.get(base + "/api/v1/runs").json()["runs"]
            assert [r["id"] for r in runs] == ["original", job["id"]]
    finally:
        from serve_helpers import kill_workers

        kill_workers(state)


def _tree_hash(folder: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            h.update(p.relative_to(folder).as_posix().encode() + p.read_bytes())
    return h.hexdigest()


def test_a_crashing_job_says_why_and_leaves_its_run_untouched(
    wordset: Path, tmp_path: Path
) -> None:
    import shutil

    from difvar.serve.jobs import JobManager
    from difvar.serve.pair_store import PairStore
    from difvar.serve.settings import JobOptions

    run = tmp_path / "run"
    shutil.copytree(CHECKPOINT, run)
    (run / "policy.zip").write_bytes(b"PK\x03\x04 this is not a policy any more")
    y, _ = sf.read(corpus_clip(wordset, "two"), dtype="float32")
    store = PairStore(tmp_path / "pairs", 16000)
    store.add(np.full((3, 64, 64), 90, np.uint8), y, 1.0)
    before = _tree_hash(run)
    jobs = JobManager(tmp_path / "jobs", store, run, poll_s=0.2)
    opts = JobOptions(**{**TINY_JOB, "eval_episodes": 0})
    a = jobs.submit(opts)
    b = jobs.submit(opts)
    assert a["status"] == "running" and b["status"] == "queued" and b["position"] == 1
    deadline = time.time() + 600  # a tiny job; minutes only on a loaded machine
    while jobs.get(a["id"])["status"] == "running" and time.time() < deadline:
        time.sleep(0.3)
        jobs.tick()
    failed = jobs.get(a["id"])
    assert failed["status"] == "failed", failed
    assert "zip" in failed["error"].lower() and "Traceback" not in failed["error"], failed["error"]
    print("crash reported as:", failed["error"])
    assert jobs.get(b["id"])["status"] == "running"  # the queue moves on
    cancelled = jobs.cancel(b["id"])
    assert cancelled["status"] == "cancelled"
    pid = jobs.get(b["id"])["pid"]
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert _tree_hash(run) == before
    assert jobs.runs() == []


def test_a_voice_job_teaches_the_hearing_and_keeps_the_policy(
    wordset: Path, tmp_path: Path
) -> None:
    """A job for a new voice (train_branches 'sound', no practice steps) ends with a run that
    has the trained policy byte for byte and a Dif-VAR whose image side is the trained one's;
    practice-free jobs that would change the eyes are refused."""
    import torch
    from pydantic import ValidationError

    from difvar.representation import load_representation
    from difvar.serve.jobs import JobManager
    from difvar.serve.pair_store import PairStore
    from difvar.serve.settings import JobOptions

    store = PairStore(tmp_path / "pairs", 16000)
    for word, grey in (("one", 90), ("two", 140)):
        y, _ = sf.read(corpus_clip(wordset, word), dtype="float32")
        store.add(np.full((3, 64, 64), grey, np.uint8), y, 1.0)
    jobs = JobManager(tmp_path / "jobs", store, CHECKPOINT, poll_s=0.2)
    opts = JobOptions(
        **{**TINY_JOB, "rl_steps": 0, "train_branches": "sound", "domain": "original"}
    )
    job = jobs.submit(opts)
    deadline = time.time() + 600  # a tiny job; minutes only on a loaded machine
    while jobs.get(job["id"])["status"] in ("queued", "running") and time.time() < deadline:
        time.sleep(0.3)
        jobs.tick()
    done = jobs.get(job["id"])
    assert done["status"] == "done", done
    assert done["progress"]["after"]["success_rate"] >= 0
    run = Path(jobs.runs()[0]["path"])
    assert (run / "policy.zip").read_bytes() == (CHECKPOINT / "policy.zip").read_bytes()
    old, new = load_representation(CHECKPOINT / "rep.pt"), load_representation(run / "rep.pt")
    a, b = old.state_dict(), new.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a if k.startswith(("f_image.", "g_image.")))
    assert any(not torch.equal(a[k], b[k]) for k in a if k.startswith("f_sound."))
    with pytest.raises(ValidationError, match="train_branches"):
        JobOptions(rl_steps=0)


def test_serve_command_refuses_bad_options_in_one_line(tmp_path: Path) -> None:
    import shutil

    from typer.testing import CliRunner

    from difvar.cli import app

    runner = CliRunner()
    r = runner.invoke(app, ["serve", "--run", str(tmp_path / "nothing")])
    assert r.exit_code == 2 and "no config.yaml" in " ".join(r.output.split())
    assert "Traceback" not in r.output
    run = tmp_path / "run"
    shutil.copytree(CHECKPOINT, run, ignore=shutil.ignore_patterns("*.zip", "*.pt"))
    shutil.copy(CHECKPOINT / "policy.zip", run)
    shutil.copy(CHECKPOINT / "rep.pt", run)
    text = (run / "config.yaml").read_text().replace("method: difvar-flat", "method: e2e")
    (run / "config.yaml").write_text(text)
    r = runner.invoke(app, ["serve", "--run", str(run)])
    assert r.exit_code == 2 and "difvar serve drives difvar-flat" in " ".join(r.output.split())
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = runner.invoke(app, ["serve", "--run", str(CHECKPOINT), "--port", str(port)])
    assert r.exit_code == 2 and "pick another --port" in " ".join(r.output.split())
