"""What does the speech recogniser hear in commands that are not speech?

    python benchmarks/nonspeech_words.py [--root data/sounds] [--sets mix-desk] [--confidence] [--tag T]

The hybrid front end adds to the MFCC what pocketsphinx hears (docs/hearing-words.md); its
commands language model is a bigram model of the set's training texts, and a clip heard as
silence under it gets its best non-empty hypothesis. Mixed sets (``mix-desk``) also hold
intents that are sounds, not words (an alarm ringing for "mute alarm"). For every clip of
those intents (no text in the manifest) this transcribes it under the general English model
and, where the set has texts, under its commands model, and counts: clips heard as words at
all, clips heard as words of the set's commands, the spoken intent those words name (the
intent whose training texts share most of them), and the commonest transcripts. A hybrid
front end that is on by default would feed those words to Dif-VAR's sound branch. As a
candidate gate, it also gives the share of each clip's frames that WebRTC's voice-activity
detector (``difvar.audio.vad.speech_flags``) calls speech, for the non-speech clips and for
the spoken ones. With ``--confidence``, the recogniser's own confidence as the next candidate:
each non-speech clip and as many spoken ones (drawn with ``SAMPLE_SEED``) are heard again under
the commands model (:meth:`PocketSphinxASR.hear`), and it counts the clips whose words come only
from the fallback (the best hypothesis was silence), the best hypothesis's posterior, and the
share of each kind that a gate "the best hypothesis has words and a posterior of at least tau"
lets through, with the share of the spoken ones let through whose words name their own intent.

Transcripts are cached in the set's folder as for training (``asr-transcripts*.json``).
Writes ``benchmarks/results/nonspeech_words[_TAG].json`` and prints it.
"""

from __future__ import annotations

import argparse
import os
import time
from collections import Counter
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from policy_probe_args import write_probe_result  # noqa: E402

from difvar.audio import read_manifest  # noqa: E402
from difvar.audio.asr import ASR_SAMPLE_RATE, PocketSphinxASR, text_words  # noqa: E402
from difvar.audio.features import load_audio  # noqa: E402
from difvar.audio.manifest import Clip  # noqa: E402
from difvar.audio.vad import speech_flags  # noqa: E402
from difvar.audio.words import set_commands_lm, set_transcripts  # noqa: E402

RESULTS = Path(__file__).parent / "results"
TOP = 8  # commonest transcripts listed
VAD_RATE = 16000  # Hz, a rate WebRTC's detector takes
QUANTILES = (10, 25, 50, 75, 90)
GATE_POSTERIORS = (0.0, 0.02, 0.05, 0.1, 0.2, 0.3)  # tau of the candidate gate
SAMPLE_SEED = 0  # the spoken clips heard beside the non-speech ones


def intent_words(clips: list[Clip]) -> dict[str, set[str]]:
    """The words of each spoken intent's training texts (intent name -> words)."""
    words: dict[str, set[str]] = {}
    for c in clips:
        text = c.extra.get("text", "")
        if c.split == "train" and text:
            words.setdefault(c.intent, set()).update(text_words(text))
    return words


def named_intent(heard: str, words: dict[str, set[str]]) -> str | None:
    """The spoken intent whose training words the transcript shares most of; None if none."""
    said = set(text_words(heard))
    best = max(words, key=lambda i: len(said & words[i]), default=None)
    return best if best is not None and said & words[best] else None


def heard_summary(transcripts: list[str], words: dict[str, set[str]]) -> dict[str, Any]:
    """Counts over the transcripts of one non-speech intent's clips."""
    vocab = set().union(*words.values()) if words else set()
    named = Counter(named_intent(t, words) for t in transcripts if t)
    n = len(transcripts)
    return {
        "clips": n,
        "heard_as_words": round(sum(bool(t) for t in transcripts) / n, 3),
        "heard_as_command_words": round(
            sum(bool(set(text_words(t)) & vocab) for t in transcripts) / n, 3
        ),
        "named_spoken_intent": {k: round(v / n, 3) for k, v in named.most_common() if k},
        "commonest": Counter(transcripts).most_common(TOP),
    }


def vad_speech_share(root: Path, paths: list[str]) -> dict[str, Any]:
    """Quantiles over clips ``paths`` of the share of their frames the VAD calls speech."""
    if not paths:
        return {"clips": 0}
    share = []
    for p in paths:
        flags = speech_flags(load_audio(root / p, VAD_RATE), VAD_RATE)
        share.append(float(flags.mean()) if len(flags) else 0.0)
    q = np.percentile(share, QUANTILES)
    return {
        "clips": len(paths),
        **{f"p{k}": round(float(v), 3) for k, v in zip(QUANTILES, q, strict=True)},
    }


def quantiles(values: list[float]) -> dict[str, float]:
    """``QUANTILES`` of ``values`` (rounded), or {} when there are none."""
    if not values:
        return {}
    q = np.percentile(values, QUANTILES)
    return {f"p{k}": round(float(v), 3) for k, v in zip(QUANTILES, q, strict=True)}


def confidence(root: Path, clips: list[Clip], quiet: list[str], lm: Any) -> dict[str, Any]:
    """The commands model's confidence, for the non-speech clips and as many spoken ones."""
    words = intent_words(clips)
    kinds = {"non_speech": [c for c in clips if c.intent in quiet]}
    spoken = [c for c in clips if c.intent not in quiet]
    pick = np.random.default_rng(SAMPLE_SEED).permutation(len(spoken))[: len(kinds["non_speech"])]
    kinds["spoken"] = [spoken[i] for i in sorted(pick)]
    asr = PocketSphinxASR(lm=lm)
    out: dict[str, Any] = {}
    for kind, cs in kinds.items():
        heard = [asr.hear(load_audio(root / c.path, ASR_SAMPLE_RATE)) for c in cs]
        n = len(cs)
        own = [named_intent(h.text, words) == c.intent for h, c in zip(heard, cs, strict=True)]
        gate = {}
        for tau in GATE_POSTERIORS:
            keep = [bool(h.best) and h.posterior >= tau for h in heard]
            kept = sum(keep)
            gate[str(tau)] = {
                "let_through": round(kept / n, 3),
                "name_their_intent": round(
                    sum(k and o for k, o in zip(keep, own, strict=True)) / n, 3
                ),
            }
        out[kind] = {
            "clips": n,
            "heard_as_words": round(sum(bool(h.text) for h in heard) / n, 3),
            "words_only_from_fallback": round(sum(h.from_fallback for h in heard) / n, 3),
            "name_their_intent": round(sum(own) / n, 3),
            "posterior_of_best_with_words": quantiles([h.posterior for h in heard if h.best]),
            "gate": gate,
        }
    return out


def measure(root: Path, with_confidence: bool = False) -> dict[str, Any]:
    """The set at ``root``: per non-speech intent, what each language model hears."""
    clips = read_manifest(root / "manifest.csv")
    quiet = sorted({c.intent for c in clips if not c.extra.get("text", "")})
    words = intent_words(clips)
    models: dict[str, Any] = {"general": None}
    if words:
        models["commands"] = set_commands_lm(root)
    out: dict[str, Any] = {"non_speech_intents": quiet, "spoken_intents": sorted(words)}
    for name, lm in models.items():
        heard = set_transcripts(root, lm=lm, paths=[c.path for c in clips if c.intent in quiet])
        out[name] = {
            i: heard_summary([heard[c.path] for c in clips if c.intent == i], words) for i in quiet
        }
    out["vad_speech_frames"] = {
        "non_speech": vad_speech_share(root, [c.path for c in clips if c.intent in quiet]),
        "spoken": vad_speech_share(root, [c.path for c in clips if c.intent not in quiet]),
    }
    if with_confidence and "commands" in models:
        out["commands_confidence"] = confidence(root, clips, quiet, models["commands"])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--root", type=Path, default=Path("data/sounds"))
    ap.add_argument("--sets", nargs="+", default=["mix-desk"])
    ap.add_argument(
        "--confidence", action="store_true", help="also the commands model's confidence (a gate)"
    )
    ap.add_argument("--tag", default="")
    args = ap.parse_args()
    for s in args.sets:
        if not (args.root / s / "manifest.csv").is_file():
            ap.error(f"--sets {s}: no {args.root / s / 'manifest.csv'} (difvar sounds build {s})")
    t0 = time.time()
    res = {
        "root": str(args.root),
        "sets": {s: measure(args.root / s, args.confidence) for s in args.sets},
    }
    write_probe_result(RESULTS, "nonspeech_words", args.tag, res, t0)


if __name__ == "__main__":
    main()
