"""Settings of ``difvar serve``: upload limits, pools, and the options of a fine-tuning job."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from difvar.config import REVISIT_TOLERANCE, RepBranches, check_policy_kept


class ServeConfig(BaseModel):
    """What the server allows and keeps (named limits, no magic numbers in the code)."""

    model_config = ConfigDict(extra="forbid")

    max_upload_bytes: int = Field(10 * 1024 * 1024, description="largest accepted upload (bytes)")
    max_image_pixels: int = Field(
        40_000_000, description="largest decoded image (pixels); bigger uploads are refused"
    )
    max_audio_seconds: float = Field(30.0, description="longest accepted recording (s)")
    min_speech_peak: float = Field(
        0.01,
        description="a recording meant to say something must peak above this (full scale = 1); "
        "quieter ones are refused as silent",
    )
    trim_db: float | None = Field(
        45.0,
        description="recordings are cut to where the sound is within this many dB of its peak "
        "(the silence before and after pressing the button goes; None: keep all). A command "
        "that starts after 0.5 s of silence reads as another intent to Dif-VAR, whose training "
        "clips start at the word",
    )
    trim_margin_ms: float = Field(
        50.0, description="sound kept before and after the trimmed part (ms); 0 cuts at the word"
    )
    silent_seconds: float = Field(1.0, description="length of the silent wav of a 'nothing' pair")
    display_size: int = Field(256, description="size (px) of the camera frames shown on the pages")
    max_worlds: int = Field(8, description="simulated worlds kept open at once (oldest closed)")
    max_goals: int = Field(10_000, description="goal ids kept for the robot API (oldest dropped)")
    mask_failed_actions: bool | None = Field(
        None,
        description="when the robot reports that its last action did nothing (/act's effect), "
        "answer the best action not yet tried without effect since its world last changed "
        "(stay is never masked); False: plain greedy; default: mask unless the policy reads "
        "the effect itself (trained with action_feedback, where masking cost Home 8 points)",
    )
    mask_tried_actions: bool = Field(
        False,
        description="remember the views of each goal's episode: from a view the robot has "
        "already acted from, answer the best action not yet answered from it (stay is never "
        "masked; `difvar evaluate --mask-tried-actions`); False: plain greedy",
    )
    revisit_tolerance: float = Field(
        REVISIT_TOLERANCE,
        gt=0.0,
        lt=1.0,
        description="mask_tried_actions: a view within this relative L2 distance of a "
        "remembered one counts as seen (a real camera's noise may need more)",
    )
    try_steps: int | None = Field(None, description="steps of a Try episode (None: the env's own)")
    job_poll_seconds: float = Field(0.5, description="how often jobs and progress are checked (s)")


class JobOptions(BaseModel):
    """Options of one fine-tuning job (Alg. 1, then an evaluation before and after)."""

    model_config = ConfigDict(extra="forbid")

    rl_steps: int = Field(
        20_000,
        ge=0,
        le=5_000_000,
        description="self-supervised PPO steps; 0: none, the robot's policy kept (with "
        "train_branches 'sound' only)",
    )
    train_branches: RepBranches = Field(
        "both",
        description="both: the robot learns the place and the words (Alg. 1); sound: only its "
        "hearing learns (a new voice or wording in a place it knows: seconds, no practice)",
    )
    rep_epochs: int = Field(15, ge=1, le=200, description="epochs of Dif-VAR fine-tuning")
    old_pairs: int = Field(2000, ge=0, le=100_000, description="|D_old|: original pairs mixed in")
    n_envs: int = Field(8, ge=1, le=64, description="envs the robot practises in at once")
    domain: str = Field("unseen", pattern="^(original|unseen)$", description="where it practises")
    eval_episodes: int = Field(
        20, ge=0, le=1000, description="evaluation episodes per intent, before and after (0: none)"
    )
    seed: int = Field(0, ge=0)

    @model_validator(mode="after")
    def _no_practice_keeps_the_eyes(self) -> JobOptions:
        check_policy_kept(self.rl_steps, self.train_branches)
        return self
