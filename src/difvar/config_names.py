"""The names, limits and base model of difvar's configs, and their YAML in and out.

:mod:`difvar.config` re-exports everything here; import it from there.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal, TypeVar, get_args

import yaml
from pydantic import BaseModel, ConfigDict

from difvar.utils import PathLike, write_text_atomic

MIN_IMAGE_SIZE = 16  # the image encoders' four stride-2 convs need at least 16 px
MAX_IMAGE_SIZE = 512
MAX_ENVS = 256  # parallel envs: more is a typo on any machine this runs on
CHECKPOINTS_PER_RUN = 10  # RLConfig.checkpoint_every = None: about this many per budget
MAX_CHECKPOINT_EVERY = 50_000
MAX_FRAME_STACK = 16  # views a features policy may remember (PPOConfig.frame_stack)
MAX_ACTION_MEMORY = 16  # past actions a policy may see (PPOConfig.action_memory)
EVAL_SEED_STRIDE = 1000  # evaluation seed s runs its envs from EvalConfig.seed + 1000 s

EnvName = Literal["row", "desk", "home", "row-real"]
"""The worlds (registered in :data:`difvar.envs.ENVS`)."""
MethodName = Literal["difvar-flat", "difvar-hier", "var", "e2e", "anr", "oracle"]
"""The methods (registered in :data:`difvar.methods.METHODS`)."""
Domain = Literal["original", "unseen"]
"""The place: the training visuals, or an unseen one (deployment)."""
Voices = Literal["train", "unseen"]
"""Who speaks the goal commands: training speakers or unseen ones (the paper's test)."""
VecEnvKind = Literal["sharded", "subproc", "dummy"]
"""How parallel envs run (see :func:`difvar.rl.vec.make_vec_env`)."""
Extractor = Literal["nature", "keypoints", "features", "features-keypoints", "features-grid"]
"""The policy's image features (see :mod:`difvar.rl.policy`)."""
FEATURE_EXTRACTORS = ("features", "features-keypoints", "features-grid")
"""The extractors that read Dif-VAR's frozen image features (``h_image``)."""
PIXEL_EXTRACTORS = ("nature", "keypoints", "features-keypoints", "features-grid")
"""The extractors that read the raw image (``image``) through a CNN of their own."""
ImageFeatures = Literal["hidden", "map"]
"""What the ``features`` policy reads of Dif-VAR's image encoder: h^I or its last conv map."""
Norm = Literal["none", "group"]
"""Normalisation after each conv of Dif-VAR's encoders."""
RepBranches = Literal["both", "sound"]
WordLM = Literal["general", "commands"]  # the hybrid front end's language model
"""What Dif-VAR's training changes: both branches, or the sound branch alone."""
RewardKind = Literal["i", "ic", "i+", "ic+"]
"""Dif-VAR's intrinsic reward (Sec. 3.2); :data:`REWARD_KINDS` says what each pays."""
GoalSamplingKind = Literal["uniform", "by_failure"]
"""How training draws each episode's command (see :mod:`difvar.rl.goals`)."""


@dataclass(frozen=True)
class RewardSpec:
    """What a reward kind pays, per step, from v^I_t, v^S_t and the goal's v^S_g."""

    current_sound: bool  # adds v^S_t . v^S_g: uses the simulator's sound trigger S_t (Eq. 5)
    rectified: bool  # every cosine term is max(0, .)
    doc: str


REWARD_KINDS: dict[str, RewardSpec] = {
    "i": RewardSpec(False, False, "Eq. 4: r = v^I_t . v^S_g (the image only)"),
    "ic": RewardSpec(
        True, False, "Eq. 5: r = v^I_t . v^S_g + v^S_t . v^S_g (adds the current sound)"
    ),
    "i+": RewardSpec(False, True, "Eq. 4 rectified: r = max(0, v^I_t . v^S_g)"),
    "ic+": RewardSpec(
        True,
        True,
        "Eq. 5 rectified: r = max(0, v^I_t . v^S_g) + max(0, v^S_t . v^S_g). A trained Dif-VAR "
        "puts other intents at negative cosines, so under Eq. 4/5 a wrong object costs reward "
        "while an empty view pays 0; rectified, wrong objects are as neutral as empty views",
    ),
}
assert set(REWARD_KINDS) == set(get_args(RewardKind))

REWARD_HELP = "intrinsic reward: " + "; ".join(
    f"{k} = {v.doc.split(':')[0]}" for k, v in REWARD_KINDS.items()
)


class StrictModel(BaseModel):
    """Base config: unknown fields are errors (a typo must not be silently ignored)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


M = TypeVar("M", bound=BaseModel)


def save_config(cfg: BaseModel, path: PathLike) -> None:
    """Write a config as YAML, atomically."""
    write_text_atomic(path, yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False))


def load_config(cls: type[M], path: PathLike) -> M:
    """Read a YAML config; errors name the file and the bad field."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: config file not found")
    data = yaml.safe_load(p.read_text(encoding="utf-8")) or {}
    try:
        return cls.model_validate(data)
    except Exception as exc:  # pydantic.ValidationError carries the field names
        raise ValueError(f"{p}: invalid {cls.__name__}: {exc}") from exc
