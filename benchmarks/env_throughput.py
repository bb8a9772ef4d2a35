"""Single-process env throughput (steps/s at 64 px) and scripted-solver success per env/domain.

    python benchmarks/env_throughput.py [--envs desk home row-real row] [--steps 3000]
                                        [--oracle-episodes 100] [--sounds-dir DIR]

Steps/s: random actions, resets included (Home and the Row-real grasp included), rendering
included, one process, one thread; reported per second of wall time and per second of the
process's CPU time (the latter does not drop when other jobs share the cores). Oracle: ``oracle_action()`` (privileged scripted solver),
episodes spread evenly over the intents, success read at the last step of each episode as the
evaluation does. Speed depends on the load: run on a quiet machine (there are 2 cores here).

Sounds do not change the speed: each env uses its default sound set when it is built, else a
tiny temporary spoken corpus (or ``--sounds-dir``). Writes
``benchmarks/results/env_throughput.json``.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from difvar.audio.corpora import SpeechCorpusSpec, build_speech_corpus  # noqa: E402
from difvar.envs import DOMAINS, make_env  # noqa: E402
from difvar.envs.base import CommandEnv  # noqa: E402
from difvar.utils import write_json  # noqa: E402

RESULTS = Path(__file__).parent / "results"
TINY_INTENTS = ("one", "two", "three", "four", "five")


def tiny_corpus(root: Path) -> Path:
    """A 5-intent spoken corpus with a handful of voices (for when no sound set is built)."""
    spec = SpeechCorpusSpec(
        name="bench-tiny", intents=TINY_INTENTS, phrases={i: (i,) for i in TINY_INTENTS}
    )
    return build_speech_corpus(
        spec, root / "bench-tiny", n_espeak=3, takes=1, jobs=1, progress=False
    )


def build(
    name: str, domain: str, sounds_dir: Path | None, tmp: Path, cache: dict[str, Path]
) -> tuple[CommandEnv, str]:
    """The env with its default sound set, else the given or a tiny temporary corpus."""
    if sounds_dir is not None:
        return make_env(name, domain=domain, sounds_dir=sounds_dir), str(sounds_dir)
    try:
        env = make_env(name, domain=domain)
        return env, env.sounds
    except FileNotFoundError:
        if "tiny" not in cache:
            cache["tiny"] = tiny_corpus(tmp)
        return make_env(name, domain=domain, sounds_dir=cache["tiny"]), "tiny temporary corpus"


def steps_per_s(env: CommandEnv, steps: int, seed: int = 0) -> tuple[float, float]:
    """Random-action steps per second of wall time and of this process's CPU time.

    On a busy machine the process gets only part of a core: steps per CPU-second is then the
    better estimate of what a quiet core does (it excludes time spent waiting for the CPU).
    """
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    n = int(env.action_space.n)
    for _ in range(100):  # warm-up (asset caches, first floor plans)
        *_, term, trunc, _ = env.step(int(rng.integers(n)))
        if term or trunc:
            env.reset()
    t, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        *_, term, trunc, _ = env.step(int(rng.integers(n)))
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t), steps / (time.process_time() - cpu)


def oracle_success(env: CommandEnv, episodes: int, seed: int = 10_000) -> dict[str, object]:
    """Scripted-solver success over ``episodes`` episodes, intents in turn."""
    per_intent: dict[str, list[bool]] = {name: [] for name in env.intent_names}
    lengths = []
    for ep in range(episodes):
        goal = ep % env.n_intents
        env.reset(seed=seed + ep, options={"goal": goal})
        info: dict = {}
        terminated = truncated = False
        t = 0
        while not (terminated or truncated):
            _, _, terminated, truncated, info = env.step(env.oracle_action())
            t += 1
        per_intent[env.intent_names[goal]].append(bool(info["is_success"]))
        lengths.append(t)
    flat = [s for v in per_intent.values() for s in v]
    return {
        "success_rate": float(np.mean(flat)),
        "episodes": len(flat),
        "per_intent": {k: float(np.mean(v)) for k, v in per_intent.items()},
        "mean_episode_steps": float(np.mean(lengths)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--envs", nargs="+", default=["desk", "home", "row-real", "row"])
    ap.add_argument("--domains", nargs="+", default=list(DOMAINS), choices=DOMAINS)
    ap.add_argument("--steps", type=int, default=3000, help="timed random-action steps")
    ap.add_argument("--oracle-episodes", type=int, default=100, help="per domain (0: skip)")
    ap.add_argument("--sounds-dir", type=Path, help="corpus folder for every env")
    ap.add_argument("--out", type=Path, default=RESULTS / "env_throughput.json")
    args = ap.parse_args()
    results: dict[str, object] = {}
    cache: dict[str, Path] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.envs:
            results[name] = {}
            for domain in args.domains:
                env, sounds = build(name, domain, args.sounds_dir, Path(tmp), cache)
                row: dict[str, object] = {"sounds": sounds}
                wall, cpu = steps_per_s(env, args.steps)
                row["steps_per_s"] = round(wall, 1)
                row["steps_per_cpu_s"] = round(cpu, 1)
                if args.oracle_episodes and hasattr(env, "oracle_action"):
                    row["oracle"] = oracle_success(env, args.oracle_episodes)
                env.close()
                results[name][domain] = row  # type: ignore[index]
                print(name, domain, row, flush=True)
    results["settings"] = {
        "image_size": 64,
        "timed_steps": args.steps,
        "oracle_episodes_per_domain": args.oracle_episodes,
        "cpu_count": os.cpu_count(),
        "machine": platform.machine(),
        "load_average_at_end": os.getloadavg(),
        "note": (
            "single process, OMP_NUM_THREADS=1, random actions, resets included; "
            "steps_per_cpu_s = steps per second of this process's CPU time (load-independent)"
        ),
    }
    write_json(args.out, results)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
