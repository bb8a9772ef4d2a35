"""Where does a Desk policy succeed? Success and Dif-VAR return by the kind of start.

    python benchmarks/desk_starts.py --run checkpoints/desk-mix-desk-onpath/policy \
        [--voices train] [--episodes 40] [--stochastic] [--tag onpath]

Desk draws each episode's start from a mixture (``DeskEnv``): anywhere over the desk
("free"), near a task object ("near"), or part of the way along the scripted solver's path
for a task ("path"); the task of a near or path start is drawn independently of the goal. A
start is "own" when its task is the goal's (both light intents count as the light task, the one
that toggles the bulb), else "other". For each goal intent and start kind this drives the run's
policy in the original place (greedy unless ``--stochastic``) and records success and the
episode's intrinsic return (the run's reward, ``ic+``): a policy that only succeeds from "own"
starts has learned the last steps of a task, not to reach it. ``--solver`` drives the scripted
solver instead, to check that the reward pays for every task.

``--steps-short J,...`` instead starts every episode exactly J solver steps short of the goal's
own task done (the training curriculum's frontier starts, ``DeskEnv.set_start_curriculum``) and
records, per goal and J, success (also by where the pill case lay at the start, on the desk
or in the drawer), how often the policy's first action is the solver's, and the action a
failed episode repeats over its last 10 steps (if one does): where along its path a task
stops being learnt, and how it fails there.
With ``--domain unseen`` those starts are in the unseen place (its desk, with every object
somewhere else): whether a fine-tuned policy can finish a task there at all.

Writes ``benchmarks/results/desk_starts[_TAG].json`` and prints it.
"""

from __future__ import annotations

import os
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from policy_probe_args import (  # noqa: E402
    load_policy_run,
    policy_probe_parser,
    probe_header,
    result_path,
)

from difvar.config import EvalConfig  # noqa: E402
from difvar.envs import env_class  # noqa: E402
from difvar.envs.desk import ACTION_NAMES, INTENT_LIGHT_OFF, INTENT_LIGHT_ON  # noqa: E402
from difvar.rl.evaluate import intrinsic_eval_env  # noqa: E402
from difvar.utils import write_json  # noqa: E402

RESULTS = Path(__file__).parent / "results"
PROBE_SEED = 777  # episodes apart from training (seed 0) and the curve's evaluation
LIGHT = (INTENT_LIGHT_ON, INTENT_LIGHT_OFF)


def start_label(kind: str, task: int | None, goal: int) -> str:
    """``free``, or ``near-own`` / ``near-other`` / ``path-own`` / ``path-other``."""
    if kind == "free" or task is None:
        return "free"
    own = task == goal or (task in LIGHT and goal in LIGHT)
    return f"{kind}-{'own' if own else 'other'}"


def probe(run: Path, voices: str, episodes: int, stochastic: bool, solver: bool) -> dict[str, Any]:
    """Per goal intent name and start label: episodes, successes, mean intrinsic return."""
    rl, rep, policy = load_policy_run(run, "desk", policy=not solver)
    names = env_class("desk").intent_names
    cfg = EvalConfig(domain="original", voices=voices, episodes_per_intent=episodes, seeds=1)
    venv = intrinsic_eval_env(rl, rep, len(names), cfg, PROBE_SEED, "cpu")
    cells: dict[tuple[int, str], list[tuple[bool, float]]] = defaultdict(list)
    obs = venv.reset()
    starts = list(zip(venv.get_attr("start_kind"), venv.get_attr("start_task"), strict=True))
    done = np.zeros(venv.num_envs, int)
    ret = np.zeros(venv.num_envs)
    with torch.inference_mode():
        while done.min() < episodes:
            if policy is None:
                act = np.array(venv.env_method("oracle_action"))
            else:
                act = policy.predict(obs, deterministic=not stochastic)[0]
            obs, reward, dones, infos = venv.step(act)
            ret += reward
            for i in np.flatnonzero(dones):
                if done[i] < episodes:
                    label = start_label(*starts[i], goal=i)
                    cells[(i, label)].append((bool(infos[i].get("is_success")), float(ret[i])))
                    done[i] += 1
                ret[i] = 0.0
            if dones.any():  # the envs reset themselves: read the new episodes' starts
                starts = list(
                    zip(venv.get_attr("start_kind"), venv.get_attr("start_task"), strict=True)
                )
    venv.close()
    out: dict[str, Any] = {}
    for (i, label), eps in sorted(cells.items()):
        wins = [s for s, _ in eps]
        out.setdefault(names[i], {})[label] = {
            "episodes": len(eps),
            "success_rate": float(np.mean(wins)),
            "mean_return": float(np.mean([r for _, r in eps])),
        }
    return out


LAST_STEPS = 10  # a failed episode "repeats" an action when its last steps are all that one


def probe_steps_short(
    run: Path,
    voices: str,
    episodes: int,
    stochastic: bool,
    steps_short: list[int],
    domain: str = "original",
) -> dict[str, Any]:
    """Per goal intent name and J: episodes started J solver steps short of the goal's own
    task in ``domain``'s place, success, and how often each action is the one a failure
    repeats at its end."""
    rl, rep, policy = load_policy_run(run, "desk")
    assert policy is not None
    names = env_class("desk").intent_names
    cfg = EvalConfig(domain=domain, voices=voices, episodes_per_intent=episodes, seeds=1)
    out: dict[str, Any] = {}
    for j in steps_short:
        venv = intrinsic_eval_env(rl, rep, len(names), cfg, PROBE_SEED + j, "cpu")
        venv.env_method("set_start_curriculum", 1.0, [j] * len(names), 1.0, [j] * len(names))
        obs, done = venv.reset(), np.zeros(venv.num_envs, int)
        recent: list[list[int]] = [[] for _ in range(venv.num_envs)]
        wins: dict[int, list[bool]] = defaultdict(list)
        places: dict[int, list[str]] = defaultdict(list)  # where each episode's case started
        agrees: dict[int, list[bool]] = defaultdict(list)  # first action == the solver's
        repeated: dict[int, dict[int, int]] = defaultdict(lambda: defaultdict(int))
        first = np.ones(venv.num_envs, bool)
        place = [m.case_parent for m in venv.get_attr("mechanics")]
        with torch.inference_mode():
            while done.min() < episodes:
                act = policy.predict(obs, deterministic=not stochastic)[0]
                if first.any():  # the solver's action, at each episode's first step only
                    expert = venv.env_method("oracle_action")
                    for i in np.flatnonzero(first & (done < episodes)):
                        agrees[i].append(bool(act[i] == expert[i]))
                    first[:] = False
                obs, _, dones, infos = venv.step(act)
                for i, a in enumerate(act):
                    recent[i] = [*recent[i][-(LAST_STEPS - 1) :], int(a)]
                for i in np.flatnonzero(dones):
                    if done[i] < episodes:
                        ok = bool(infos[i].get("is_success"))
                        wins[i].append(ok)
                        places[i].append(place[i])
                        if not ok and len(set(recent[i])) == 1:
                            repeated[i][recent[i][0]] += 1
                        done[i] += 1
                    recent[i] = []
                    first[i] = True
                if dones.any():  # the envs reset themselves: where do the new cases lie
                    place = [m.case_parent for m in venv.get_attr("mechanics")]
        venv.close()
        for i, name in enumerate(names):
            by_place: dict[str, list[bool]] = defaultdict(list)
            for won, where in zip(wins[i], places[i], strict=True):
                by_place[where].append(won)
            out.setdefault(name, {})[str(j)] = {
                "episodes": len(wins[i]),
                "success_rate": float(np.mean(wins[i])),
                "success_by_case_place": {
                    w: float(np.mean(v)) for w, v in sorted(by_place.items())
                },
                "case_place_episodes": {w: len(v) for w, v in sorted(by_place.items())},
                "first_action_is_the_solvers": float(np.mean(agrees[i])),
                "failures_repeating": {ACTION_NAMES[a]: n for a, n in sorted(repeated[i].items())},
            }
    return out


def main() -> None:
    ap = policy_probe_parser(__doc__, "a Desk policy folder", episodes=40)
    ap.add_argument("--solver", action="store_true", help="the scripted solver, not the policy")
    ap.add_argument(
        "--steps-short",
        default="",
        help="comma-separated J: start J solver steps short of the goal's own task instead",
    )
    ap.add_argument(
        "--domain",
        default="original",
        choices=("original", "unseen"),
        help="the place of --steps-short's episodes (the other probes use the original place)",
    )
    args = ap.parse_args()
    t0 = time.time()
    actions = "solver" if args.solver else ("sampled" if args.stochastic else "greedy")
    short = [int(x) for x in args.steps_short.split(",") if x.strip()]
    if short and (args.solver or min(short) < 1):
        ap.error("--steps-short: J >= 1, and for the policy (not with --solver)")
    if args.domain != "original" and not short:
        ap.error("--domain unseen: only with --steps-short")
    per_intent = (
        probe_steps_short(args.run, args.voices, args.episodes, args.stochastic, short, args.domain)
        if short
        else probe(args.run, args.voices, args.episodes, args.stochastic, args.solver)
    )
    res = {
        **probe_header(args, actions),
        **({"steps_short": short, "domain": args.domain} if short else {}),
        "per_intent": per_intent,
        "wall_seconds": round(time.time() - t0, 1),
    }
    out = result_path(RESULTS, "desk_starts", args.tag)
    write_json(out, res)
    for name, by_start in res["per_intent"].items():
        cells = ", ".join(
            f"{k} {v['success_rate']:.0%} of {v['episodes']}"
            + (
                f" (return {v['mean_return']:.1f})"
                if "mean_return" in v
                else f" (failures repeating {v['failures_repeating']})"
            )
            for k, v in by_start.items()
        )
        print(f"{name}: {cells}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
