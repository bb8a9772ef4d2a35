"""Typed configuration for every stage (pydantic), with YAML in and out.

Every run directory holds its resolved config (``config.yaml``), so a run can be read,
resumed and reproduced from its folder alone. The names a config accepts are typed here once
(:data:`EnvName`, :data:`MethodName`, :data:`RewardKind`, :data:`Domain`, ...); the command line
builds its options from these fields (:mod:`difvar.options`), so its choices, defaults and help
are the configs'.
"""

from __future__ import annotations

from typing import Any, ClassVar

from pydantic import Field, model_validator

# Evaluation and the demo's budget (difvar.config_eval), re-exported: every config is
# imported from here.
from difvar.config_eval import REVISIT_TOLERANCE as REVISIT_TOLERANCE
from difvar.config_eval import DemoBudget as DemoBudget
from difvar.config_eval import EvalConfig as EvalConfig

# The names, limits, base model and YAML functions (difvar.config_names), re-exported so that
# every config name is imported from here.
from difvar.config_names import CHECKPOINTS_PER_RUN as CHECKPOINTS_PER_RUN
from difvar.config_names import EVAL_SEED_STRIDE as EVAL_SEED_STRIDE
from difvar.config_names import FEATURE_EXTRACTORS as FEATURE_EXTRACTORS
from difvar.config_names import MAX_ACTION_MEMORY as MAX_ACTION_MEMORY
from difvar.config_names import MAX_CHECKPOINT_EVERY as MAX_CHECKPOINT_EVERY
from difvar.config_names import MAX_ENVS as MAX_ENVS
from difvar.config_names import MAX_FRAME_STACK as MAX_FRAME_STACK
from difvar.config_names import MAX_IMAGE_SIZE as MAX_IMAGE_SIZE
from difvar.config_names import MIN_IMAGE_SIZE as MIN_IMAGE_SIZE
from difvar.config_names import PIXEL_EXTRACTORS as PIXEL_EXTRACTORS
from difvar.config_names import REWARD_HELP as REWARD_HELP
from difvar.config_names import REWARD_KINDS as REWARD_KINDS
from difvar.config_names import Domain as Domain
from difvar.config_names import EnvName as EnvName
from difvar.config_names import Extractor as Extractor
from difvar.config_names import GoalSamplingKind as GoalSamplingKind
from difvar.config_names import ImageFeatures as ImageFeatures
from difvar.config_names import MethodName as MethodName
from difvar.config_names import Norm as Norm
from difvar.config_names import RepBranches as RepBranches
from difvar.config_names import RewardKind as RewardKind
from difvar.config_names import RewardSpec as RewardSpec
from difvar.config_names import StrictModel as StrictModel
from difvar.config_names import VecEnvKind as VecEnvKind
from difvar.config_names import Voices as Voices
from difvar.config_names import WordLM as WordLM
from difvar.config_names import load_config as load_config
from difvar.config_names import save_config as save_config


class MFCCConfig(StrictModel):
    """MFCC features as in the authors' code: 16 kHz, 40 coefficients, 25 ms / 10 ms, 100 frames."""

    sample_rate: int = Field(16000, description="Hz; every clip is resampled to this rate")
    n_mfcc: int = Field(40, description="coefficients per frame (m)")
    win_ms: float = Field(25.0, description="analysis window length in ms")
    hop_ms: float = Field(10.0, description="hop between frames in ms")
    n_frames: int = Field(100, description="frames per clip (l); pad with zeros or truncate")
    n_mels: int = Field(64, description="mel bands before the DCT")


class RepModelConfig(StrictModel):
    """Dif-VAR network sizes (Sec. 3.1): encoders f^I, f^S, heads g^I, g^S, b^I."""

    image_size: int = Field(
        64,
        ge=MIN_IMAGE_SIZE,
        le=MAX_IMAGE_SIZE,
        description="input images are (3, image_size, image_size)",
    )
    image_channels: tuple[int, ...] = (16, 32, 64, 128)
    sound_channels: tuple[int, ...] = (32, 64, 128)
    hidden_dim: int = Field(256, description="d_I = d_S, size of h^I and h^S")
    proj_hidden: int = 128
    embed_dim: int = Field(32, description="d, size of z^I and z^S on the unit sphere")
    n_frames: int = 100
    n_mfcc: int = 40
    word_bins: int = Field(
        0,
        ge=0,
        description="hybrid sound front end: each sound input has this many more columns, the "
        "hashed words the ASR heard (difvar.audio.words), read by a branch of f^S beside the "
        "MFCC CNN; 0 = MFCC only (the paper)",
    )
    word_lm: WordLM = Field(
        "general",
        description="the ASR's language model for the word branch: pocketsphinx's general "
        "English one, or commands = a bigram model of the sound set's training texts",
    )
    word_hidden: int = Field(64, ge=1, description="width of f^S's word branch")
    # Without normalisation the image encoder died (constant output) on Desk and Row-real
    # pairs; checkpoints saved before this field existed load as 'none'.
    norm: Norm = Field(
        "group", description="normalisation after each encoder conv: group = GroupNorm (8 groups)"
    )


class RepTrainConfig(StrictModel):
    """Training of Dif-VAR with SupCon + BCE (Eq. 2), or SSC + BCE when fine-tuning (Alg. 1)."""

    model: RepModelConfig = RepModelConfig()
    epochs: int = Field(12, ge=1)
    batch_size: int = Field(256, ge=2, description="pairs per step (contrastive needs two)")
    lr: float = Field(1e-3, gt=0)
    weight_decay: float = Field(1e-5, ge=0)
    # Measured on Row (docs/design.md, "Reward geometry"): at 0.1 the intents' centroids keep
    # cosines from -0.41 to +0.31 (a wrong block can pay), at 0.25 they lie at -0.24 to -0.41,
    # near a simplex; use the rectified rewards (i+, ic+) with it.
    temperature: float = Field(0.25, gt=0, description="SupCon tau (Eq. 1 / Eq. 6)")
    alpha_contrastive: float = Field(1.0, ge=0, description="alpha_1 in Eq. 2")
    alpha_bce: float = Field(1.0, ge=0, description="alpha_2 in Eq. 2")
    val_fraction: float = Field(
        0.1, ge=0, lt=1, description="held-out fraction of pairs for image metrics"
    )
    image_shift: int = Field(
        2, ge=0, description="max random image shift (px) used as augmentation"
    )
    image_augment: float = Field(
        0.0,
        ge=0,
        le=1,
        description="share of each batch's images seen as another camera would: a zoom and "
        "brightness, contrast and colour gains (difvar.representation.image_views); 0 = the "
        "paper (shifts only)",
    )
    image_zoom: float = Field(0.15, ge=0, lt=1, description="image_augment: zoom factor 1 +- this")
    image_jitter: float = Field(
        0.25, ge=0, lt=1, description="image_augment: brightness, contrast, colour gains 1 +- this"
    )
    sound_augment: float = Field(
        0.0,
        ge=0,
        le=1,
        description="fraction of each batch's sounds heard as a random view instead: rate, "
        "shift, SpecAugment-style time and coefficient masks, loudness, noise, plus the "
        "vocal-tract-length and telephone-band levers below "
        "(difvar.representation.generalisation.augment_mfcc); 0 = the paper's clean MFCC",
    )
    sound_vtlp: float = Field(
        0.15, ge=0, lt=1, description="sound_augment: vocal-tract-length warp, 1 +- this"
    )
    sound_band_limit_p: float = Field(
        0.3, ge=0, le=1, description="sound_augment: chance a view is a telephone band"
    )
    sound_branch_dropout: float = Field(
        0.0,
        ge=0,
        le=1,
        description="sound_augment, hybrid front end: share of views that keep only the "
        "ASR's words or only the MFCC (half each), so both branches learn the intents",
    )
    train_branches: RepBranches = Field(
        "both",
        description="what the optimiser changes: both branches (the paper), or only the sound "
        "branch (f^S, g^S) of a Dif-VAR given as init, its image branch, empty head and so "
        "h^I, v^I and the reward's image side kept as they are, so a policy trained on them "
        "needs no new RL (new voices or wordings for a trained robot)",
    )
    seed: int = Field(0, ge=0)
    device: str = "auto"
    num_threads: int = Field(
        1,
        ge=1,
        description="torch CPU threads. 1 = the same bits on every run and machine; with more, "
        "float sums split across threads depend on the thread count (one of five "
        "2-thread runs differ at 1e-7 in the loss)",
    )
    proxy_steps: int = Field(
        0,
        ge=0,
        description="steps per fold of the leave-one-engine/family/phrasing-out sound proxies "
        "written to rep-metrics.json (difvar.representation.generalisation; 300 is the budget "
        "of benchmarks/sound_sets.py); 0 = only the unseen split's breakdown by engine and wording",
    )


class CollectConfig(StrictModel):
    """Collection of (I, S, y) pairs with an exploration policy."""

    env: EnvName = Field("row", description="the world")
    sounds: str = Field("", description="sound set; empty = the env's own default")
    domain: Domain = Field("original", description="the place the pairs are collected in")
    n: int = Field(20000, ge=1, description="number of pairs")
    steps_per_episode: int = Field(
        10, ge=1, description="exploration states visited per scene layout"
    )
    seed: int = Field(0, ge=0)
    image_size: int = Field(64, ge=MIN_IMAGE_SIZE, le=MAX_IMAGE_SIZE)
    near_miss: float = Field(
        0.0,
        ge=0,
        le=1,
        description="share of views that are near misses: one or two moves (or a turn) from "
        "a pre-grasp pose, where the grasp fails (row-real only); 0 = the views as before",
    )
    word_bins: int = Field(
        0,
        ge=0,
        description="hybrid sound front end: the pairs' sounds carry the ASR's hashed words "
        "(this many bins) after the MFCC, and a Dif-VAR trained on them has the word branch "
        "(difvar.audio.words); 0 = MFCC only (the paper)",
    )
    env_kwargs: dict[str, Any] = Field(
        default_factory=dict,
        description="more keywords of the world's constructor (`--env-option KEY=VALUE`), e.g. "
        "aligned_start=true (row-real, desk); the policy's run must name the same ones",
    )


OLD_PAIRS_SEED_OFFSET = 7919
"""Fresh D_old pairs (a run without its training pairs file) are collected with the fine-tuning
seed + this offset, so they are neither the user's pairs nor the training pairs."""


class PPOConfig(StrictModel):
    """Stable-Baselines3 PPO hyper-parameters."""

    learning_rate: float = Field(3e-4, gt=0)
    n_steps: int = Field(128, ge=2, description="rollout steps per env between updates")
    batch_size: int = Field(256, ge=2)
    n_epochs: int = Field(4, ge=1)
    gamma: float = Field(0.95, gt=0, le=1)
    gae_lambda: float = Field(0.95, ge=0, le=1)
    clip_range: float = Field(0.2, gt=0)
    ent_coef: float = Field(0.01, ge=0)
    vf_coef: float = Field(0.5, ge=0)
    max_grad_norm: float = Field(0.5, gt=0)
    target_kl: float | None = Field(
        None,
        gt=0,
        description="SB3's early stop of an update's epochs once the approximate KL passes "
        "1.5 x target_kl; None = never (training from scratch). Fine-tuning sets it "
        "(FinetuneConfig.rl_target_kl)",
    )
    features_dim: int = Field(128, ge=1, description="NatureCNN output (extractor 'nature')")
    extractor: Extractor = Field(
        "keypoints",
        description="image features: SB3 NatureCNN, a CNN with spatial soft-argmax keypoints, "
        "an MLP layer on the frozen Dif-VAR image features h^I, or that layer reading h^I and "
        "the keypoints of its own CNN on the raw image (features-keypoints: where things are, "
        "which h^I does not tell), or that layer reading h^I and the grid of cells of its own "
        "stride-2 CNN on the raw image (features-grid: the image's layout kept; "
        "difvar.rl.policy)",
    )
    keypoints: int = Field(
        32, ge=1, description="soft-argmax maps of the keypoints (and features-keypoints) extractor"
    )
    appearance_dim: int = Field(
        64, ge=1, description="keypoints extractor: pooled appearance vector"
    )
    grid_channels: int = Field(
        64, ge=1, description="features-grid extractor: channels of each cell of its CNN's grid"
    )
    grid_cells: int = Field(
        8, ge=1, description="features-grid extractor: the grid is grid_cells x grid_cells"
    )
    grid_width: int = Field(
        128, ge=1, description="features-grid extractor: width of the layer on the grid's cells"
    )
    features_width: int = Field(
        256, ge=1, description="features extractor: width of its layer on [h^I, v^I, v^S_g, M]"
    )
    image_features: ImageFeatures = Field(
        "hidden",
        description="features extractor: what it reads of the frozen Dif-VAR image encoder: "
        "'hidden' = h^I (hidden_dim floats), 'map' = the encoder's last convolution map "
        "(channels x 4 x 4 at 64 px), where things are in the image before the fc layer that "
        "makes h^I",
    )
    head_width: int = Field(128, ge=1, description="hidden layer of the pi and vf heads")
    scale_embeddings: bool = Field(
        False,
        description="features extractor: v^I and v^S_g times sqrt(d), on the scale of the "
        "layer-normalised h^I (as unit vectors the command is 1/d of an h^I dimension)",
    )
    frame_stack: int = Field(
        1,
        ge=1,
        le=MAX_FRAME_STACK,
        description="features extractor: the policy sees h^I and v^I of its last k views "
        "(zeros before the episode's first), a short memory for worlds the camera shows in "
        "part (Home); 1 = the current view only",
    )
    action_memory: int = Field(
        0,
        ge=0,
        le=MAX_ACTION_MEMORY,
        description="the policy also sees its last k actions of the episode, one-hot, newest "
        "first (zeros before the first): a memory that lets a deterministic policy keep a "
        "direction instead of looping between views; 0 = the paper (no memory)",
    )
    self_imitation: float = Field(
        0.0,
        ge=0,
        description="weight of the self-imitation loss (difvar.rl.sil): after each update the "
        "policy also imitates its own past episodes that earned at least sil_min_return, where "
        "they did better than its value expects; 0 = the paper (plain PPO)",
    )
    sil_batches: int = Field(4, ge=1, description="self-imitation steps per PPO update")
    sil_value_coef: float = Field(0.01, ge=0, description="self-imitation: value term weight")
    sil_capacity: int = Field(
        50_000, ge=1, description="self-imitation: transitions kept for replay"
    )
    sil_min_return: float = Field(
        1.0, description="self-imitation: an episode's summed intrinsic reward needed to keep it"
    )
    ent_coef_final: float | None = Field(
        None,
        ge=0,
        description="entropy coefficient reached at env step ent_anneal_end, linearly from "
        "ent_coef at ent_anneal_start (a sharper policy, meant to bring its greedy actions "
        "closer to its sampled ones); None = ent_coef throughout (the paper)",
    )
    ent_anneal_start: int = Field(
        0, ge=0, description="env step where the annealing starts (Ours (H): each sub-policy's)"
    )
    ent_anneal_end: int = Field(0, ge=0, description="env step where it reaches ent_coef_final")

    @model_validator(mode="after")
    def _anneal_has_a_span(self) -> PPOConfig:
        if self.ent_coef_final is not None and self.ent_anneal_end <= self.ent_anneal_start:
            raise ValueError(
                f"ent_anneal_end {self.ent_anneal_end} must come after ent_anneal_start "
                f"{self.ent_anneal_start} when ent_coef_final is set"
            )
        return self

    def ent_coef_at(self, step: int) -> float:
        """The entropy coefficient at env step ``step`` (the schedule of ``ent_coef_final``)."""
        if self.ent_coef_final is None:
            return self.ent_coef
        span = self.ent_anneal_end - self.ent_anneal_start
        frac = min(1.0, max(0.0, (step - self.ent_anneal_start) / span))
        return self.ent_coef + frac * (self.ent_coef_final - self.ent_coef)

    @model_validator(mode="after")
    def _stack_needs_features(self) -> PPOConfig:
        if self.frame_stack > 1 and self.extractor not in FEATURE_EXTRACTORS:
            raise ValueError(
                f"frame_stack {self.frame_stack} needs extractor 'features' (it stacks "
                f"Dif-VAR's image features), not {self.extractor!r}"
            )
        return self


CURRICULUM_ENVS = ("desk",)  # worlds whose envs can start along their solver's path


class StartCurriculumConfig(StrictModel):
    """An adaptive reverse curriculum over training starts (``difvar.rl.curriculum``).

    A share of training episodes starts ``j`` scripted-solver steps short of the goal's own
    task done, ``j`` uniform in ``[1, reach]``, or, for a ``frontier`` share of them, in the
    band ``[ceil(reach / growth), reach]`` (the farthest starts; at a reach past the path's
    length, the free start). Each goal's reach grows by ``growth`` when those episodes (the
    frontier's, when there is one) succeed at least ``raise_at`` of the time and shrinks when
    they succeed less than ``lower_at``. Only the training envs change: evaluation draws the
    world's own starts. The reward stays Dif-VAR's.
    """

    share: float = Field(
        0.0,
        ge=0,
        le=1,
        description="share of training episodes started by the curriculum (0 = off, the paper)",
    )
    frontier: float = Field(
        0.0,
        ge=0,
        le=1,
        description="share of the curriculum's episodes that start in the band "
        "[reach / growth, reach] (and decide the reach); 0 = all uniform in [1, reach]",
    )
    first_reach: int = Field(4, ge=1, description="each goal's reach at the start (solver steps)")
    max_reach: int = Field(100, ge=1, description="the reach never grows past this")
    growth: float = Field(1.5, gt=1, description="factor on the reach when it grows or shrinks")
    raise_at: float = Field(0.5, gt=0, le=1, description="success rate that grows the reach")
    lower_at: float = Field(
        0.1, ge=0, lt=1, description="success rate below which the reach shrinks"
    )
    window: int = Field(
        20, ge=1, description="curriculum episodes of a goal that decide each change"
    )

    @model_validator(mode="after")
    def _bounds_ordered(self) -> StartCurriculumConfig:
        if self.lower_at >= self.raise_at:
            raise ValueError(f"lower_at {self.lower_at} must be below raise_at {self.raise_at}")
        if self.first_reach > self.max_reach:
            raise ValueError(f"first_reach {self.first_reach} exceeds max_reach {self.max_reach}")
        return self


class RLConfig(StrictModel):
    """RL with the intrinsic reward of a trained representation (Sec. 3.2)."""

    env: EnvName = Field("row", description="the world")
    sounds: str = Field("wordset", description="sound set")
    method: MethodName = Field("difvar-flat", description="the method (difvar.methods)")
    steps: int = Field(200_000, ge=1, description="total PPO env steps")
    n_envs: int = Field(8, ge=1, le=MAX_ENVS, description="parallel envs")
    vec_env: VecEnvKind = Field(
        "sharded", description="sharded = few workers with several envs each (see difvar.rl.vec)"
    )
    reward: RewardKind = Field("ic+", description=REWARD_HELP)
    image_size: int = Field(64, ge=MIN_IMAGE_SIZE, le=MAX_IMAGE_SIZE, description="camera px")
    ppo: PPOConfig = PPOConfig()
    checkpoint_every: int | None = Field(
        None,
        ge=1,
        description="env steps between policy checkpoints (written atomically, for resume); "
        f"None = steps / {CHECKPOINTS_PER_RUN}, at least one PPO rollout and at most "
        f"{MAX_CHECKPOINT_EVERY}",
    )
    seed: int = Field(0, ge=0)
    device: str = "auto"
    torch_threads: int = Field(1, ge=1)
    env_kwargs: dict[str, Any] = Field(default_factory=dict)
    goal_sampling: GoalSamplingKind = Field(
        "uniform",
        description="how training draws each episode's goal intent: uniform, or by_failure = "
        "more often the intents the policy fails on in training (difvar.rl.goals); "
        "evaluation always draws uniformly or per intent",
    )
    goal_sampling_floor: float = Field(
        0.2,
        gt=0,
        description="by_failure: weight of an intent always reached, against 1 + floor for "
        "one never reached",
    )
    goal_sampling_window: int = Field(
        100, ge=1, description="by_failure: last training episodes per intent that count"
    )
    goal_sampling_min_episodes: int = Field(
        10, ge=1, description="by_failure: episodes of an intent before its rate counts"
    )
    goal_augment: float = Field(
        0.0,
        ge=0,
        le=1,
        description="share of training episodes whose command the policy hears as a random "
        "augmented view (the view of train-rep --sound-augment: rate, shift, masks, noise, "
        "vocal-tract warp, telephone band), so that it learns to follow a v^S_g off the "
        "training clips; the reward keeps the clip itself and evaluation never augments; "
        "0 = the paper",
    )
    start_curriculum: StartCurriculumConfig = StartCurriculumConfig()

    @model_validator(mode="after")
    def _curriculum_has_a_solver(self) -> RLConfig:
        if self.start_curriculum.share > 0 and self.env not in CURRICULUM_ENVS:
            raise ValueError(
                f"start_curriculum needs a world whose starts can follow a solver's path "
                f"({', '.join(CURRICULUM_ENVS)}), not {self.env!r}"
            )
        return self

    @property
    def word_bins(self) -> int:
        """The hybrid sound front end's word bins of this run's worlds (env option
        ``word_bins``; 0 = MFCC only): every sound the robot hears must carry as many."""
        return int(self.env_kwargs.get("word_bins", 0))

    @property
    def word_lm(self) -> WordLM:
        """The language model of the worlds' recogniser (env option ``word_lm``)."""
        return self.env_kwargs.get("word_lm", "general")  # type: ignore[no-any-return]


def check_policy_kept(rl_steps: int, train_branches: RepBranches) -> None:
    """A fine-tuning without RL steps keeps the trained policy, which reads the image branch's
    h^I and v^I: only a sound-branch fine-tuning may do that (``ValueError`` otherwise)."""
    if rl_steps == 0 and train_branches != "sound":
        raise ValueError(
            "rl_steps 0 keeps the trained policy, which reads the image branch's h^I and v^I: "
            "fine-tune only the sound branch (train_branches 'sound') or give RL steps"
        )


class FinetuneConfig(StrictModel):
    """Fine-tuning by a non-expert (Alg. 1): user pairs D, old pairs D_old, then self-supervised RL."""

    old_pairs: int = Field(
        2000, ge=0, description="|D_old|: original training pairs mixed with the user's"
    )
    rep_epochs: int = Field(15, ge=1, description="epochs over D_new = D_old + D")
    rep_lr: float = Field(3e-4, gt=0)
    sound_augment: float = Field(
        0.0,
        ge=0,
        le=1,
        description="share of spoken sounds Dif-VAR hears as a random augmented view while "
        "fine-tuning (as train-rep --sound-augment; 0 = the paper: a few recordings of one "
        "person are then seen exactly as recorded)",
    )
    image_augment: float = Field(
        0.0,
        ge=0,
        le=1,
        description="share of the images Dif-VAR sees as another camera would while "
        "fine-tuning (zoom, light and colour; as RepTrainConfig.image_augment): the user's few "
        "hundred views of the new place are not learned by heart; 0 = the paper",
    )
    batch_size: int = Field(128, ge=2)
    temperature: float = Field(0.25, gt=0, description="tau of the SSC loss (Eq. 6)")
    alpha_contrastive: float = Field(1.0, ge=0)
    alpha_bce: float = Field(1.0, ge=0)
    rl_steps: int = Field(
        100_000,
        ge=0,
        description="self-supervised PPO steps in the deployment domain; 0 = none, the trained "
        "policy kept as it is (only with train_branches 'sound', whose h^I and v^I it was "
        "trained on stay unchanged)",
    )
    train_branches: RepBranches = Field(
        "both",
        description="what the Dif-VAR step changes: both branches (Alg. 1), or only the sound "
        "branch, for a person whose voice or words are new and whose place is not: the image "
        "side, and so the policy's view of the world, stays as trained",
    )
    reward: RewardKind | None = Field(
        None,
        description="RL fine-tuning reward; None = the trained run's. Alg. 1 uses r^i plus "
        "v^S_t . v^S_g when the env gives S_t ('ic'). A reward other than the one the policy's "
        "value function was trained on can wreck it: Row, ic+ -> i+, went from 93 % to 5 % "
        "within 5k PPO steps (returns halve, so staying at the goal gets negative advantages)",
    )
    rl_learning_rate: float = Field(
        1e-4,
        gt=0,
        description="PPO learning rate of the RL fine-tuning (the trained policy's own, 3e-4 by "
        "default, let a near-deterministic Row policy jump: approximate KL 0.2-0.46 per update "
        "and training success 1.0 -> 0.37 within 20k steps; docs/design.md, 'Fine-tuning')",
    )
    rl_target_kl: float | None = Field(
        0.02,
        gt=0,
        description="PPO target_kl of the RL fine-tuning (early stop of an update's epochs); "
        "None = no limit",
    )
    domain: Domain = Field("unseen", description="where the robot practises (deployment)")
    n_envs: int = Field(8, ge=1, le=MAX_ENVS)
    seed: int = Field(0, ge=0)
    device: str = "auto"

    # fields added after fine-tuning grids were committed: left out of a cell's arguments while
    # at their default, so finished cells keep their spec (experiments.grid) and are reused
    LATER_FIELDS: ClassVar[tuple[str, ...]] = ("sound_augment", "image_augment", "train_branches")

    @model_validator(mode="after")
    def _no_rl_keeps_the_image_side(self) -> FinetuneConfig:
        check_policy_kept(self.rl_steps, self.train_branches)
        return self

    def cell_kwargs(self) -> dict[str, Any]:
        """What a fine-tuning grid cell's result depends on: every field but the per-cell
        ``rl_steps`` and ``seed`` and the ``device`` (``FinetuneConfig(**kw)`` rebuilds it)."""
        kw = self.model_dump(exclude={"rl_steps", "seed", "device"})
        for name in self.LATER_FIELDS:
            if kw[name] == type(self).model_fields[name].default:
                del kw[name]
        return kw
