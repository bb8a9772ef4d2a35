"""Latency of the robot API's ``POST /api/v1/act`` over loopback HTTP, 1 and 8 concurrent clients.

    python benchmarks/serve_latency.py [--run checkpoints/row-wordset] [--requests 400]
                                       [--clients 1 8] [--note "..."]

Starts the real ``difvar serve`` in a subprocess on a free 127.0.0.1 port, posts one goal
(a wordset clip), then each client (its own process, one keep-alive socket, the request bytes
made once so the load generator costs little CPU) sends ``--requests`` ``act`` calls back to
back: a 64x64 PNG camera frame of the run's world, the
robot state and the goal id; the answer is the action, v^I . v^S_g and the empty flag. A
request's latency is from sending it to having parsed the JSON answer. Also times
``Robot.act`` in-process (Dif-VAR image encoder + policy, one torch thread) to show what HTTP
adds, and the server's CPU time per request (which other jobs on the machine inflate far less
than latency). Targets: p50 <= 5 ms, p99 <= 15 ms. The load average is recorded: numbers taken beside
other jobs on this 2-core machine are slower than on a quiet one. Writes
``benchmarks/results/serve_latency.json``.
"""

from __future__ import annotations

import argparse
import io
import multiprocessing as mp
import os
import platform
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from difvar.utils import write_json  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"
TARGET_P50_MS = 5.0
TARGET_P99_MS = 15.0
WARMUP = 50
START_TIMEOUT_S = 300.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def percentiles(ms: list[float]) -> dict[str, float]:
    a = np.asarray(ms)
    return {
        "p50_ms": round(float(np.percentile(a, 50)), 3),
        "p99_ms": round(float(np.percentile(a, 99)), 3),
        "mean_ms": round(float(a.mean()), 3),
        "max_ms": round(float(a.max()), 3),
        "n": len(ms),
    }


def act_request(port: int, goal: str, png: bytes, robot: str) -> bytes:
    """The bytes of one ``POST /api/v1/act`` (multipart: image, goal_id, robot), keep-alive."""
    b = "difvar-bench-boundary"
    parts = [
        f'--{b}\r\nContent-Disposition: form-data; name="goal_id"\r\n\r\n{goal}\r\n'.encode(),
        f'--{b}\r\nContent-Disposition: form-data; name="robot"\r\n\r\n{robot}\r\n'.encode(),
        f'--{b}\r\nContent-Disposition: form-data; name="image"; filename="v.png"\r\n'
        "Content-Type: image/png\r\n\r\n".encode()
        + png
        + b"\r\n",
        f"--{b}--\r\n".encode(),
    ]
    body = b"".join(parts)
    head = (
        f"POST /api/v1/act HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
        f"Content-Type: multipart/form-data; boundary={b}\r\nContent-Length: {len(body)}\r\n\r\n"
    )
    return head.encode() + body


def exchange(sock: socket.socket, request: bytes) -> dict:
    """Send one request on a keep-alive connection; the parsed JSON answer (status 200 only)."""
    import json

    sock.sendall(request)
    buf = b""
    while b"\r\n\r\n" not in buf:
        chunk = sock.recv(65536)
        if not chunk:
            raise ConnectionError("the server closed the connection")
        buf += chunk
    head, _, rest = buf.partition(b"\r\n\r\n")
    status = head.split(b" ", 2)[1]
    length = next(
        int(line.split(b":", 1)[1])
        for line in head.split(b"\r\n")
        if line.lower().startswith(b"content-length:")
    )
    while len(rest) < length:
        rest += sock.recv(65536)
    if status != b"200":
        raise RuntimeError(f"act answered {status.decode()}: {rest[:200]!r}")
    return json.loads(rest[:length])


def client(port: int, request: bytes, n: int, barrier, out) -> None:  # type: ignore[no-untyped-def]
    """One client process on one keep-alive socket: ``WARMUP`` then ``n`` timed requests.

    A raw socket with the request prepared once, so the load generator takes little of the
    CPU the server shares with it on this machine.
    """
    with socket.create_connection(("127.0.0.1", port)) as sock:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        for _ in range(WARMUP):
            exchange(sock, request)
        barrier.wait()
        lat = []
        for _ in range(n):
            t0 = time.perf_counter()
            exchange(sock, request)
            lat.append((time.perf_counter() - t0) * 1e3)
    out.put(lat)


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (s)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def frame_and_goal(run: Path) -> tuple[bytes, str, bytes, object]:
    """A camera frame (PNG) and robot state of the run's world, and a command recording."""
    import csv

    from PIL import Image

    from difvar.audio.corpora import corpus_dir
    from difvar.serve.robot import Robot, World

    robot = Robot(run)
    world = World(robot.cfg, "unseen", seed=0)
    img, state = world.view().copy(), world.obs["robot"].copy()
    world.close()
    buf = io.BytesIO()
    Image.fromarray(img.transpose(1, 2, 0)).save(buf, format="PNG")
    root = corpus_dir(robot.cfg.sounds)
    with (root / "manifest.csv").open() as f:
        row = next(r for r in csv.DictReader(f) if r["split"] == "unseen")
    return (
        buf.getvalue(),
        ",".join(f"{x:.6g}" for x in state),
        (root / row["path"]).read_bytes(),
        (
            robot,
            img,
            state,
        ),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", type=Path, default=REPO / "checkpoints" / "row-wordset")
    ap.add_argument("--requests", type=int, default=400, help="timed requests per client")
    ap.add_argument("--clients", type=int, nargs="+", default=[1, 8])
    ap.add_argument("--note", default="", help="e.g. 'beside a PPO training job'")
    ap.add_argument("--out", type=Path, default=RESULTS / "serve_latency.json")
    args = ap.parse_args()

    import httpx
    import torch

    from difvar.audio import ensure_corpus
    from difvar.methods.base import run_config

    torch.set_num_threads(1)
    ensure_corpus(run_config(args.run).sounds)
    png, robot_state, clip, (robot, img, state) = frame_and_goal(args.run)
    v, _, _ = robot.goal(np.zeros((100, 40), np.float32) + 1.0)
    compute = []
    for i in range(WARMUP + args.requests):
        t0 = time.perf_counter()
        robot.act(img, state, v)
        if i >= WARMUP:
            compute.append((time.perf_counter() - t0) * 1e3)

    load_before = os.getloadavg()
    port = free_port()
    tmp = Path(tempfile.mkdtemp(prefix="serve-latency-"))
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO / "src")}
    log = (tmp / "server.log").open("wb")
    server = subprocess.Popen(
        [sys.executable, "-m", "difvar.cli", "serve", "--run", str(args.run), "--port", str(port),
         "--pairs", str(tmp / "pairs"), "--state", str(tmp / "state")],
        stdout=log, stderr=subprocess.STDOUT, env=env, cwd=REPO,
    )  # fmt: skip
    base = f"http://127.0.0.1:{port}"
    results: dict[str, object] = {}
    try:
        deadline = time.time() + START_TIMEOUT_S
        while True:
            try:
                if httpx.get(base + "/api/v1/health", timeout=5).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if server.poll() is not None or time.time() > deadline:
                raise SystemExit(f"the server did not start; see {tmp / 'server.log'}")
            time.sleep(0.3)
        goal = httpx.post(base + "/api/v1/goal", files={"audio": ("c.wav", clip)}, timeout=30)
        goal_id = goal.json()["goal_id"]
        request = act_request(port, goal_id, png, robot_state)
        with socket.create_connection(("127.0.0.1", port)) as sock:  # the request is right
            answer = exchange(sock, request)
        assert {"action", "similarity", "empty"} <= set(answer), answer
        ctx = mp.get_context("fork")
        for n in args.clients:
            barrier, out = ctx.Barrier(n), ctx.Queue()
            procs = [
                ctx.Process(target=client, args=(port, request, args.requests, barrier, out))
                for _ in range(n)
            ]
            for p in procs:
                p.start()
            cpu0, t0 = cpu_seconds(server.pid), time.perf_counter()
            lat = [x for _ in procs for x in out.get()]
            wall = time.perf_counter() - t0
            cpu = cpu_seconds(server.pid) - cpu0
            for p in procs:
                p.join()
            stats = percentiles(lat)
            stats["throughput_rps"] = round(len(lat) / wall, 1)
            stats["server_cpu_ms_per_request"] = round(1e3 * cpu / len(lat), 3)
            stats["meets_target"] = (
                stats["p50_ms"] <= TARGET_P50_MS and stats["p99_ms"] <= TARGET_P99_MS
            )
            results[f"clients_{n}"] = stats
            print(f"{n} client(s): p50 {stats['p50_ms']} ms, p99 {stats['p99_ms']} ms")
    finally:
        server.terminate()
        server.wait(timeout=20)
        log.close()
    report = {
        "what": "POST /api/v1/act over loopback HTTP (64x64 PNG + robot state + goal id)",
        "run": str(args.run),
        "targets": {"p50_ms": TARGET_P50_MS, "p99_ms": TARGET_P99_MS},
        "in_process_act": percentiles(compute),
        **results,
        "requests_per_client": args.requests,
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "torch": torch.__version__,
            "load_average_before": [round(x, 2) for x in load_before],
            "load_average_after": [round(x, 2) for x in os.getloadavg()],
        },
        "note": args.note,
    }
    write_json(args.out, report)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
