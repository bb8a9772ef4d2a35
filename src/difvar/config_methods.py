"""Configs of the methods beside the flat Dif-VAR (Ours (H), VAR, E2E, ANR, Oracle) and of
``difvar experiment table1``, typed as every stage's in :mod:`difvar.config` (whose
:class:`~difvar.config.StrictModel`, names and limits they use)."""

from __future__ import annotations

from pydantic import Field

from difvar.config import MAX_ENVS, Domain, EnvName, StrictModel, VecEnvKind, Voices


class TaskRLConfig(StrictModel):
    """PPO on the simulator's hand-tuned task reward (E2E, ANR, Oracle), with auxiliary losses.

    The auxiliary heads classify the intent of the current view (image, ``M + 1`` classes with
    the empty intent) and the goal command's intent (sound, ``M`` classes, E2E only); their
    cross-entropy is minimised on each PPO rollout after the PPO update, with the same optimizer.
    """

    image_features: int = Field(128, ge=1, description="NatureCNN output size for the image")
    sound_features: int = Field(
        64, ge=1, description="MFCC CNN output size for the goal sound (E2E)"
    )
    sound_channels: tuple[int, ...] = Field((16, 32, 64), description="MFCC CNN conv widths")
    hidden: int = Field(128, ge=1, description="width of the pi and vf hidden layers")
    aux_image_coef: float = Field(1.0, ge=0, description="weight of the view-intent loss; 0 = none")
    aux_sound_coef: float = Field(
        1.0, ge=0, description="weight of the goal-intent loss (E2E only)"
    )
    aux_epochs: int = Field(
        1, ge=0, description="passes over each rollout for the auxiliary losses"
    )


class HierConfig(StrictModel):
    """Dif-VAR (H): one PPO policy per group of intents, chosen by Eq. 7 (Sec. 3.2).

    ``groups`` is the lookup table L as a partition of the intent ids: ``groups[j]`` are the
    intents policy j fulfils. ``None``: the env's default (``HIER_GROUPS``) or ``n_policies``
    contiguous groups. ``features_dim`` / ``hidden`` of each sub-policy: ``None`` chooses them so
    that all sub-policies together have the flat policy's number of trainable parameters.
    """

    groups: list[list[int]] | None = None
    n_policies: int = Field(2, ge=1, description="number of groups when groups is None")
    features_dim: int | None = Field(None, ge=1)
    hidden: int | None = Field(None, ge=1)
    param_tolerance: float = Field(
        0.03, ge=0, description="max relative gap to the flat policy's parameter count"
    )


class VARConfig(StrictModel):
    """VAR (Chang et al. 2021): Dif-VAR's network trained with a triplet loss on (I, S+, S-)."""

    margin: float = Field(
        0.5, ge=0, description="triplet margin on squared distances of unit vectors"
    )
    alpha_triplet: float = Field(1.0, ge=0)
    alpha_bce: float = Field(
        1.0, ge=0, description="weight of the empty-intent BCE (gating, Eq. 3)"
    )
    equal_label_budget: bool = Field(
        True,
        description="fine-tuning: use len(pairs) // 2 triplets so VAR gets as many labels "
        "as Dif-VAR's len(pairs) pairs",
    )


class ANRConfig(StrictModel):
    """ASR + NLU + RL: pocketsphinx transcribes, a text classifier predicts, RL acts."""

    asr_cache: str | None = Field(
        None,
        description="JSON file of cached transcripts (default: the sound set's own, "
        "<set>/asr-transcripts.json, shared by every run on that set)",
    )
    ngram_min: int = Field(1, ge=1, description="char n-gram range of the TF-IDF features")
    ngram_max: int = Field(4, ge=1)
    nlu_c: float = Field(10.0, gt=0, description="inverse L2 strength of the logistic regression")
    nlu_clean_text: bool = Field(
        True, description="also train the NLU on the manifest's transcripts (not only ASR output)"
    )
    train_on_predicted: bool = Field(
        True, description="RL training uses the NLU's intents (False: ground truth)"
    )


class Table1Config(StrictModel):
    """``difvar experiment table1``: all methods on one (env, sound set), Table 1's SR."""

    env: EnvName = "row"
    sounds: str = "wordset"
    methods: list[str] = Field(
        default_factory=lambda: ["anr", "e2e", "var", "difvar-flat", "difvar-hier", "oracle"]
    )
    steps: int = Field(200_000, ge=1, description="PPO env steps per method and seed")
    seeds: int = Field(1, ge=1)
    pairs: int = Field(20_000, ge=1, description="training pairs for Dif-VAR and VAR")
    rep_epochs: int = Field(10, ge=1)
    n_envs: int = Field(4, ge=1, le=MAX_ENVS)
    vec_env: VecEnvKind = "sharded"
    episodes_per_intent: int = Field(50, ge=1, description="test episodes per intent (paper: 50)")
    eval_seeds: int = Field(1, ge=1)
    eval_domain: Domain = Field(
        "original", description="the test's place (Table 1: the original place)"
    )
    eval_voices: Voices = Field(
        "unseen", description="who speaks the test's commands (Table 1: unseen speakers)"
    )
    seed: int = Field(0, ge=0)
    rep: str | None = Field(
        None, description="a trained Dif-VAR folder to reuse (all seeds) instead of training one"
    )
    rep_pairs: str | None = Field(
        None, description="the pairs file rep was trained on (default: its rep-metrics.json)"
    )
