"""One person: a voice the robot never heard, and Alg. 1 with that person's own recordings.

The paper's answer to new voices is fine-tuning (Alg. 1). Here a *person* is one TTS voice of an
engine that the robot's whole training left out (:mod:`difvar.audio.subset`): they record each
command some number of times (:func:`record_person`), teach the robot with part of those
recordings while it looks at the objects, plus a few silent "nothing here" views
(:func:`difvar.experiments.user.collect_person_pairs`), and are tested on recordings they did
not teach with. Two numbers measure how well the robot hears them:

* :func:`person_accuracy`: Dif-VAR's nearest-centroid intent accuracy on the test recordings;
* :func:`success_with_person_goals`: the robot's success when the person's test recordings are
  the goal commands (greedy actions, one env per intent, the original place by default).

Used by ``benchmarks/person_adaptation.py``; a real person follows the same steps with
``difvar serve`` (or a folder of pairs) and ``difvar finetune``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from difvar.audio.asr import CommandsLM
from difvar.audio.convert import slug
from difvar.audio.corpora import CORPORA, SpeechCorpusSpec, corpus_dir, render_voice
from difvar.audio.features import DEFAULT_MFCC, load_audio
from difvar.audio.manifest import Clip, read_manifest
from difvar.audio.voices import Voice, available_voices
from difvar.audio.words import recording_sound
from difvar.config import EvalConfig, MFCCConfig
from difvar.methods import get_method
from difvar.methods.base import run_config
from difvar.representation import load_representation
from difvar.representation.generalisation import accuracy_report, embed_sounds
from difvar.representation.train import nearest_centroid

Recording = tuple[int, Path]  # (intent id, WAV file)
Wording = Literal["any", "held-out"]


@dataclass(frozen=True)
class PersonRecordings:
    """What one person recorded: ``enrol`` to teach with, ``test`` to be judged on.

    Both are lists of ``(intent id, WAV path)``; ``enrol`` is ordered round-robin over the
    intents (its first K items are the K recordings of a session with K of them).
    """

    voice: Voice
    intents: tuple[str, ...]
    enrol: list[Recording]
    test: list[Recording]
    clips: list[Clip]  # every take with what was said (``extra["text"]``), prosody and take

    def session(self, k: int) -> list[Recording]:
        """The first ``k`` enrolment recordings (every intent within one of the others)."""
        if not 1 <= k <= len(self.enrol):
            raise ValueError(f"a session has 1..{len(self.enrol)} recordings, got {k}")
        return self.enrol[:k]


def find_voice(voice_id: str) -> Voice:
    """The installed voice ``engine:name`` (e.g. ``flite:awb``, ``piper:en_US-joe-medium``);
    ``ValueError`` lists them."""
    voices = {v.id: v for v in available_voices(neural=True)}
    if voice_id not in voices:
        flite_fest = sorted(k for k in voices if not k.startswith("espeak-ng"))
        raise ValueError(
            f"voice {voice_id!r} is not installed; flite/festival/neural voices here: {flite_fest} "
            "(espeak-ng voices are espeak-ng:<accent>+<variant>)"
        )
    return voices[voice_id]


def check_unheard(sounds: str, voice: Voice) -> None:
    """``ValueError`` unless ``voice`` (its speaker and its recorded person) is absent from the
    training split of the built set ``sounds``: a person must be new to the robot."""
    train = [c for c in read_manifest(corpus_dir(sounds) / "manifest.csv") if c.split == "train"]
    speaker = slug(voice.id)
    heard = [
        c.path
        for c in train
        if c.speaker == speaker
        or (c.engine != "espeak-ng" and c.extra.get("person") == voice.person)
    ]
    if heard:
        raise ValueError(
            f"{voice.id} is heard in training of {sounds} ({len(heard)} clips, e.g. {heard[0]}); "
            "pick an unseen voice or a set without its engine"
        )


def record_person(
    sounds: str,
    voice: Voice,
    out: Path,
    *,
    enrol_per_intent: int,
    test_per_intent: int,
    wording: Wording = "any",
    seed: int = 0,
    cfg: MFCCConfig = DEFAULT_MFCC,
) -> PersonRecordings:
    """``voice`` says every command of the spoken set ``sounds`` ``enrol + test`` times.

    The takes vary in rate and pitch and, but for the first, are augmented (noise, level,
    stretch, pitch, shift) as the set's own clips are. ``wording="held-out"``: the person
    says only the set's held-out phrasings (``unseen_phrases``, never said in training: their
    own words), ``"any"``: the set's taught phrasings. Takes ``0 .. enrol-1`` are for teaching,
    the rest for testing; the WAVs go to ``out``.
    """
    spec = CORPORA.get(sounds)
    if not isinstance(spec, SpeechCorpusSpec):
        raise ValueError(f"{sounds!r} is not a built-in spoken set; a person speaks one of those")
    if wording == "held-out":
        lacking = [i for i in spec.intents if not spec.unseen_phrases.get(i)]
        if lacking:
            raise ValueError(f"{sounds}: no held-out phrasings for {lacking}")
        spec = replace(spec, phrases=dict(spec.unseen_phrases), unseen_phrases={})
    elif wording == "any":
        spec = replace(spec, unseen_phrases={})
    else:
        raise ValueError(f"wording must be 'any' or 'held-out', got {wording!r}")
    if enrol_per_intent < 1 or test_per_intent < 1:
        raise ValueError("a person needs at least one enrolment and one test take per command")
    takes = enrol_per_intent + test_per_intent
    clips = render_voice(spec, voice, out, takes=takes, seed=seed, cfg=cfg)
    intents = tuple(spec.intents)
    by: dict[tuple[int, int], Path] = {
        (intents.index(c.intent), int(c.extra["take"])): out / c.path for c in clips
    }
    enrol = [(i, by[(i, t)]) for t in range(enrol_per_intent) for i in range(len(intents))]
    test = [(i, by[(i, t)]) for i in range(len(intents)) for t in range(enrol_per_intent, takes)]
    return PersonRecordings(voice, intents, enrol, test, clips)


def recordings_mfcc(
    recordings: list[Recording],
    cfg: MFCCConfig = DEFAULT_MFCC,
    word_bins: int = 0,
    lm: CommandsLM | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Sounds ``(K, l, m)`` float32 (read as a user's recording is: VAD, level; with the ASR's
    words for a hybrid front end, heard with language model ``lm``,
    :func:`difvar.audio.words.recording_sound`) and intents ``(K,)``."""
    feats = np.stack(
        [recording_sound(load_audio(p, cfg.sample_rate), cfg, word_bins, lm) for _, p in recordings]
    )
    return feats.astype(np.float32), np.array([i for i, _ in recordings], dtype=np.int64)


def person_accuracy(
    rep_path: Path, mfcc: np.ndarray, labels: np.ndarray, intents: tuple[str, ...]
) -> dict[str, Any]:
    """Nearest-centroid intent accuracy of Dif-VAR ``rep_path`` on the person's sounds:
    ``{"accuracy", "clips", "per_intent"}``."""
    model = load_representation(rep_path, "cpu")
    pred = nearest_centroid(embed_sounds(model, mfcc), model.centroids.numpy())
    return accuracy_report(pred, labels, list(intents))


def success_with_person_goals(
    run_dir: Path,
    goals: tuple[np.ndarray, np.ndarray],
    *,
    domain: str = "original",
    episodes_per_intent: int = 50,
    seeds: int = 1,
) -> dict[str, Any]:
    """Success of a flat Dif-VAR run (``difvar-flat``) with ``goals`` = ``(mfcc, intents)`` as
    the goal commands: each episode draws one of the person's recordings of its intent."""
    rl = run_config(run_dir)
    if rl.method != "difvar-flat":
        raise ValueError(f"{run_dir}: a {rl.method} run; this measure runs difvar-flat policies")
    cfg = EvalConfig(
        domain=domain, voices="unseen", episodes_per_intent=episodes_per_intent, seeds=seeds
    )  # type: ignore[arg-type]
    res = get_method(rl.method).evaluate_run(
        run_dir, cfg, progress=False, env_overrides={"goal_sounds": goals}
    )
    return res | {"goals": "the person's test recordings"}
