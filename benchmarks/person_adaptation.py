"""Adapting to one person: a voice held out from everything, before and after Alg. 1.

    python benchmarks/person_adaptation.py [--sounds wordset] [--without-engine flite]
        [--person flite:awb] [--sessions 10,20,40] [--test-per-intent 10]
        [--pairs 12000 --rep-epochs 10 --rl-steps 105000] [--ft-rl-steps 20000]
        [--episodes-per-intent 50] [--work runs/person-row]

1. The sound set without one whole TTS engine (``difvar.audio.subset``): the robot's Dif-VAR
   and policy never hear that engine (Row, the demo's budget by default).
2. The person: one voice of the left-out engine says every command ``max(sessions)/n_intents``
   times to teach with and ``--test-per-intent`` more times to be tested on (rate, pitch and
   the set's augmentation vary per take).
3. Before: Dif-VAR's nearest-centroid accuracy on the person's test recordings, and Row success
   with them as the goal commands (original place, greedy); also success with the set's own
   unseen speakers (to see that adapting to one person costs the others nothing).
4. For each session size K: the person teaches K recordings (round-robin over the commands)
   plus ceil(K/4) silent "nothing here" views while the robot looks at the objects
   (``collect_person_pairs``), Alg. 1 (``difvar finetune``'s code: SSC + BCE on D_old + D, then
   ``--ft-rl-steps`` of self-supervised PPO in the original place with the person's own
   recordings as goals), and the same three numbers after.

Each stage is kept in ``--work`` and skipped when run again; writes
``benchmarks/results/person_adaptation.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path
from typing import Any, get_args

os.environ.setdefault("OMP_NUM_THREADS", "1")

from difvar.audio.corpora import corpus_dir  # noqa: E402
from difvar.audio.subset import make_subset, source_of  # noqa: E402
from difvar.audio.words import run_hearing_lm  # noqa: E402
from difvar.config import (  # noqa: E402
    CollectConfig,
    EvalConfig,
    FinetuneConfig,
    PPOConfig,
    RepBranches,
    RepTrainConfig,
    RLConfig,
)
from difvar.experiments.person import (  # noqa: E402
    PersonRecordings,
    check_unheard,
    find_voice,
    person_accuracy,
    record_person,
    recordings_mfcc,
    success_with_person_goals,
)
from difvar.experiments.user import collect_person_pairs, goal_sounds_from_key  # noqa: E402
from difvar.methods import get_method  # noqa: E402
from difvar.methods.base import run_config  # noqa: E402
from difvar.methods.finetune import finetune_representation  # noqa: E402
from difvar.pipeline import collect, train_rep  # noqa: E402
from difvar.representation import load_representation  # noqa: E402
from difvar.representation.train import REP_FILE  # noqa: E402
from difvar.representation.user_pairs import load_user_pairs  # noqa: E402
from difvar.rl.train import keep_policy  # noqa: E402
from difvar.utils import read_json, write_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
METHOD = "difvar-flat"
EMPTY_PER_RECORDINGS = 4  # one silent "nothing here" view per this many recordings
HEARING_BINS, HEARING_EPOCHS, HEARING_LR = 256, 10, 5e-4  # --hearing commands (hearing-words.md)


def measure(
    run: Path,
    rep: Path,
    person: PersonRecordings,
    intents: tuple[str, ...],
    episodes: int,
    success: bool = True,
) -> dict[str, Any]:
    """The person's accuracy; with ``success``, also success with their recordings as goals
    and with the set's own unseen voices (original place, greedy). A run whose Dif-VAR hears
    the recogniser's words hears the recordings so too."""
    rl = run_config(run)
    lm = run_hearing_lm(rl.sounds, rl.word_bins, rl.word_lm)
    mfcc, labels = recordings_mfcc(person.test, word_bins=rl.word_bins, lm=lm)
    acc = person_accuracy(rep, mfcc, labels, intents)
    out: dict[str, Any] = {
        "person_accuracy": acc["accuracy"],
        "person_accuracy_per_intent": acc["per_intent"],
        "person_clips": acc["clips"],
    }
    if not success:
        return out
    person_goals = success_with_person_goals(
        run, (mfcc, labels), domain="original", episodes_per_intent=episodes
    )
    others = get_method(METHOD).evaluate_run(
        run,
        EvalConfig(domain="original", voices="unseen", episodes_per_intent=episodes),
        progress=False,
    )
    return out | {
        "success_person_goals": person_goals["success_rate"],
        "success_person_goals_per_intent": person_goals["per_intent"],
        "success_unseen_voices": others["success_rate"],
        "episodes_per_intent": episodes,
    }


def commands_hearing(run: Path, work: Path, n_pairs: int, seed: int) -> Path:
    """The robot ``run`` with a Dif-VAR that also hears the recogniser's words (the commands
    language model): ``n_pairs`` pairs in its world, its sound branch trained on them with
    branch dropout, its policy kept (``difvar keep-policy``). Each step resumes."""
    rl = run_config(run)
    pairs, rep, out = work / "pairs-words.h5", work / "rep-hear", work / "policy-hear"
    if not pairs.is_file():
        print(f"collecting {n_pairs} pairs that hear the commands' words", flush=True)
        kwargs = {**rl.env_kwargs, "word_lm": "commands"}
        cfg = CollectConfig(
            env=rl.env, sounds=rl.sounds, n=n_pairs, seed=seed, word_bins=HEARING_BINS,
            env_kwargs=kwargs,
        )  # fmt: skip
        collect(cfg, pairs)
    if not (rep / REP_FILE).is_file():
        print("training the hearing (sound branch only)", flush=True)
        hearing = RepTrainConfig(
            epochs=HEARING_EPOCHS, lr=HEARING_LR, sound_augment=1.0, sound_branch_dropout=0.5,
            train_branches="sound", seed=seed,
        )  # fmt: skip
        train_rep(pairs, rep, hearing, rl.sounds, init=load_representation(run / REP_FILE))
    if not (out / "policy.zip").is_file():
        keep_policy(run, rep, out, {"kept_policy_of": str(run), "hearing": str(rep)})
    return out


def command_line(args: argparse.Namespace) -> str:
    """The command that reproduces this result (flags at their values, unset ones left out)."""
    parts = ["python benchmarks/person_adaptation.py"]
    for k, v in vars(args).items():
        flag = "--" + k.replace("_", "-")
        if k in ("work", "out") or v is None or v is False:
            continue
        parts.append(flag if v is True else f"{flag} {v}")
    return " ".join(parts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--env", default="row")
    ap.add_argument("--sounds", default="wordset", help="a built-in spoken set")
    ap.add_argument("--without-engine", default="flite", help="the TTS engine left out of training")
    ap.add_argument("--person", default="flite:awb", help="engine:voice, of the left-out engine")
    ap.add_argument("--sessions", default="10,20,40", help="recordings the person teaches with")
    ap.add_argument("--test-per-intent", type=int, default=10)
    ap.add_argument("--pairs", type=int, default=12_000)
    ap.add_argument("--rep-epochs", type=int, default=10)
    ap.add_argument("--rep-threads", type=int, default=1)
    ap.add_argument("--rl-steps", type=int, default=105_000)
    ap.add_argument("--ft-rl-steps", type=int, default=20_000)
    ap.add_argument("--ft-old-pairs", type=int, default=FinetuneConfig().old_pairs)
    ap.add_argument("--ft-rep-epochs", type=int, default=FinetuneConfig().rep_epochs)
    ap.add_argument("--ft-sound-augment", type=float, default=FinetuneConfig().sound_augment)
    ap.add_argument(
        "--ft-train-branches",
        choices=get_args(RepBranches),
        default=FinetuneConfig().train_branches,
        help="sound: fine-tune only Dif-VAR's sound branch (with --ft-rl-steps 0 the policy is "
        "kept as trained)",
    )
    ap.add_argument(
        "--rep-only",
        action="store_true",
        help="fine-tune Dif-VAR only and measure the person's accuracy (no RL, no success)",
    )
    ap.add_argument("--episodes-per-intent", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--base-run",
        type=Path,
        default=None,
        help="adapt this trained run instead of training one without --without-engine",
    )
    ap.add_argument(
        "--wording",
        default="any",
        choices=("any", "held-out"),
        help="held-out: the person says only the set's held-out phrasings (their own words)",
    )
    ap.add_argument(
        "--hearing",
        choices=("mfcc", "commands"),
        default="mfcc",
        help="commands: first give the robot a Dif-VAR that also hears the recogniser's words "
        "(listening for the set's training texts; its sound branch retrained on --pairs pairs, "
        "its policy kept: docs/hearing-words.md), then adapt that robot",
    )
    ap.add_argument("--work", type=Path, default=ROOT / "runs" / "person-row")
    ap.add_argument("--out", type=Path, default=RESULTS / "person_adaptation.json")
    args = ap.parse_args()
    sessions = sorted({int(x) for x in args.sessions.split(",") if x.strip()})
    voice = find_voice(args.person)
    work = args.work
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.time()

    if args.base_run is not None:  # an existing robot; the person must be new to it
        run = args.base_run
        rl = run_config(run)
        sounds, env_name, source = rl.sounds, rl.env, source_of(rl.sounds)
        base = {"run": str(run), "rl_steps": int(read_json(run / "run.json")["steps"])}
    else:  # a robot trained without the person's whole engine
        if voice.engine != args.without_engine:
            raise SystemExit(
                f"--person {args.person} is not a voice of the left-out engine "
                f"{args.without_engine}"
            )
        env_name, source = args.env, args.sounds
        sounds = make_subset(args.sounds, [args.without_engine]).name
        print(f"sound set {sounds}: {args.sounds} without {args.without_engine}", flush=True)
        pairs, rep, run = work / "pairs.h5", work / "rep", work / "policy"
        if not pairs.is_file():
            print(f"collecting {args.pairs} pairs in {env_name}", flush=True)
            collect(CollectConfig(env=env_name, sounds=sounds, n=args.pairs), pairs)
        if not (rep / REP_FILE).is_file():
            print(f"training Dif-VAR ({args.rep_epochs} epochs)", flush=True)
            train_rep(
                pairs,
                rep,
                RepTrainConfig(epochs=args.rep_epochs, num_threads=args.rep_threads),
                sounds,
            )
        cfg = RLConfig(
            env=env_name,
            sounds=sounds,
            method=METHOD,
            steps=args.rl_steps,
            ppo=PPOConfig(extractor="features"),
        )  # type: ignore[arg-type]
        print(f"PPO {args.rl_steps} steps (resumes)", flush=True)
        get_method(METHOD).train(cfg, run, rep=rep)
        rl = cfg
        base = {"pairs": args.pairs, "rep_epochs": args.rep_epochs, "rl_steps": args.rl_steps}
    if args.hearing == "commands":
        run = commands_hearing(run, work, args.pairs, args.seed)
        rl = run_config(run)
        base["hearing"] = {"word_bins": rl.word_bins, "word_lm": rl.word_lm, "run": str(run)}
    check_unheard(sounds, voice)

    intents = tuple(read_json(corpus_dir(sounds) / "corpus.json")["intents"])
    n_intents = len(intents)
    per_intent = math.ceil(max(sessions) / n_intents)
    person = record_person(
        source,
        voice,
        work / f"person-{voice.engine}-{voice.name}",
        wording=args.wording,
        enrol_per_intent=per_intent,
        test_per_intent=args.test_per_intent,
        seed=args.seed,
    )
    result: dict[str, Any] = {
        "command": command_line(args),
        "env": env_name,
        "sounds": sounds,
        "left_out_of_training": (
            read_json(corpus_dir(sounds) / "corpus.json").get("subset_of") or {}
        ).get("without_engines", []),
        "person": voice.id,
        "wording": args.wording,
        "recordings": {"enrol_per_intent": per_intent, "test_per_intent": args.test_per_intent},
        "base": base,
        "finetune": {
            "rl_steps": None if args.rep_only else args.ft_rl_steps,
            "old_pairs": args.ft_old_pairs,
            "rep_epochs": args.ft_rep_epochs,
            "sound_augment": args.ft_sound_augment,
            "train_branches": args.ft_train_branches,
        },
        "machine": "2-core CPU (developer machine)",
    }
    before_path = work / "before.json"
    if not before_path.is_file():
        m = measure(
            run, run / REP_FILE, person, intents, args.episodes_per_intent, not args.rep_only
        )
        write_json(before_path, m)
    result["before"] = read_json(before_path)
    print("before", json.dumps(result["before"]), flush=True)

    result["after"] = {}
    for k in sessions:
        cell = work / f"after-{k}.json"
        if not cell.is_file():
            t = time.time()
            folder = work / f"session-{k}"
            collect_person_pairs(
                env_name,
                folder,
                person.session(k),
                math.ceil(k / EMPTY_PER_RECORDINGS),
                domain="original",
                sounds=sounds,
                seed=args.seed + k,
            )
            lm = run_hearing_lm(sounds, rl.word_bins, rl.word_lm)
            user = load_user_pairs(folder, word_bins=rl.word_bins, lm=lm)
            goals = goal_sounds_from_key(folder, user.names, user.sounds)
            out = work / f"finetuned-{k}"
            ft = FinetuneConfig(
                domain="original",
                rl_steps=args.ft_rl_steps,
                old_pairs=args.ft_old_pairs,
                rep_epochs=args.ft_rep_epochs,
                sound_augment=args.ft_sound_augment,
                train_branches=args.ft_train_branches,
                seed=args.seed,
            )
            t_ft = time.time()
            if args.rep_only:
                rep_path, _ = finetune_representation(run, user, out, ft, progress=False)
                t_ft = time.time() - t_ft
                m = measure(out, rep_path, person, intents, 0, success=False)
            else:
                get_method(METHOD).finetune(run, user, out, ft, goal_sounds=goals, progress=False)
                t_ft = time.time() - t_ft
                m = measure(out, out / REP_FILE, person, intents, args.episodes_per_intent)
            m.update(
                {
                    "user_pairs": len(user),
                    "user_empty": int(user.empty.sum()),
                    "finetune_seconds": round(t_ft, 1),  # Alg. 1 alone (D_old collected too)
                    "wall_seconds": round(time.time() - t, 1),  # with the pairs and measures
                }
            )
            write_json(cell, m)
        result["after"][str(k)] = read_json(cell)
        print(f"after {k}", json.dumps(result["after"][str(k)]), flush=True)
    result["wall_seconds_this_call"] = round(time.time() - t0, 1)
    write_json(args.out, result)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
