"""Configs of evaluation (:class:`EvalConfig`: the paper's two test settings and the greedy
decodings) and of ``difvar demo``'s budget, typed as every stage's in :mod:`difvar.config`, which
re-exports them."""

from __future__ import annotations

from pydantic import Field, model_validator

from difvar.config_names import EVAL_SEED_STRIDE, MAX_ENVS, Domain, Extractor, StrictModel, Voices

#: greedy decoding with tried actions masked: a view within this relative L2 distance of a
#: remembered one is that view again (the worlds' views repeat exactly; a real camera's noise
#: needs more)
REVISIT_TOLERANCE = 1e-3


class EvalConfig(StrictModel):
    """Evaluation: success rate per intent and per domain."""

    domain: Domain = Field(
        "unseen", description="the place: original (the training visuals) or unseen (a new one)"
    )
    voices: Voices = Field(
        "unseen",
        description="who speaks the goal commands: training or unseen speakers (Table 1 = "
        "original place, unseen voices; Table 3 = unseen place, unseen voices)",
    )
    episodes_per_intent: int = Field(50, ge=1, description="test episodes per intent and seed")
    seeds: int = Field(3, ge=1, description="env seeds (each a fresh set of layouts)")
    deterministic: bool = True
    mask_failed_actions: bool = Field(
        False,
        description="greedy actions that never repeat an action that did nothing (the env's "
        "info['action_effect'] = -1: a move into a wall, closing closed fingers) until an "
        "action changes the world; 'stay' is never masked; False = plain greedy (the paper)",
    )
    mask_tried_actions: bool = Field(
        False,
        description="greedy actions with a memory of the episode: from a view the robot has "
        "already acted from, the best action not yet taken from it (breaks the loops of a "
        "policy that sees only the present); 'stay' is never masked; False = plain greedy",
    )
    revisit_tolerance: float = Field(
        REVISIT_TOLERANCE,
        gt=0.0,
        lt=1.0,
        description="mask_tried_actions: a camera view within this relative L2 distance of a "
        "remembered one (image or h^I, and v^I) counts as seen",
    )
    seed: int = Field(10_000, ge=0)

    @model_validator(mode="after")
    def _mask_needs_greedy(self) -> EvalConfig:
        for name in ("mask_failed_actions", "mask_tried_actions"):
            if getattr(self, name) and not self.deterministic:
                raise ValueError(f"{name} masks greedy actions: it needs deterministic")
        return self

    def env_seed(self, s: int) -> int:
        """The env seed of evaluation seed ``s`` (``0 <= s < seeds``)."""
        return self.seed + EVAL_SEED_STRIDE * s


class DemoBudget(StrictModel):
    """``difvar demo``'s budget: the defaults fit in ~20 minutes on a 2-core machine."""

    pairs: int = Field(12_000, ge=1, description="image-sound pairs collected in Row")
    rep_epochs: int = Field(10, ge=1, description="Dif-VAR training epochs")
    rep_threads: int = Field(
        2,
        ge=1,
        description="torch threads for Dif-VAR training (the demo runs one stage at a time, so "
        "training may use both cores of a 2-core machine; at most the machine's CPU count)",
    )
    # 93.5 % at 150k and 90.5 % at 105k PPO steps on unseen speakers, quiet 2-core machine
    # (benchmarks/results/demo_2core_quiet.json); 105k keeps the demo within 20 minutes
    rl_steps: int = Field(105_000, ge=1, description="PPO env steps")
    n_envs: int = Field(8, ge=1, le=MAX_ENVS, description="parallel envs")
    extractor: Extractor = Field(
        "features", description="policy extractor; MLP on the frozen image features: ~2x steps/s"
    )
    episodes_per_intent: int = Field(50, ge=1, description="test episodes per intent")
    seeds: int = Field(1, ge=1, description="evaluation seeds")
