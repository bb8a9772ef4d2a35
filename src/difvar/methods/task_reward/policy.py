"""The task-reward baselines' networks: image, robot, intent and sound features, auxiliary
heads, and PPO that also trains them.

* :class:`TaskFeatures`: NatureCNN on ``image``; ``robot`` and the one-hot ``goal_intent`` as
  they are; :class:`SoundCNN` on the goal MFCC ``goal_sound`` (E2E). Keys ``label_*`` are never read.
* :class:`AuxPolicy`: SB3's multi-input actor-critic with two classification heads, the intent
  of the current view (image features, ``M + 1`` classes) and of the goal (sound features).
* :class:`AuxPPO`: after each PPO update it minimises the heads' cross-entropy on the labels of
  the same rollout with the policy's optimizer (:func:`make_aux_ppo` builds one).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from stable_baselines3 import PPO
from stable_baselines3.common.policies import MultiInputActorCriticPolicy
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, NatureCNN
from stable_baselines3.common.vec_env import VecEnv
from torch import nn

from difvar.audio.features import is_silence
from difvar.config import RLConfig
from difvar.config_methods import TaskRLConfig
from difvar.methods.task_reward.observations import LABEL_PREFIX
from difvar.representation.model import MFCCStandardisation
from difvar.rl.ppo import head_arch, new_ppo


class SoundCNN(MFCCStandardisation):
    """A small CNN on a standardised MFCC ``(N, l, m)`` -> ``(N, out_dim)`` (E2E's sound branch).

    ``mean`` / ``std`` (per coefficient, from the training sounds) become the buffers
    ``mfcc_mean`` / ``mfcc_std`` (:class:`~difvar.representation.model.MFCCStandardisation`).
    Silence (S = 0) gives zero features.
    """

    def __init__(
        self, channels: tuple[int, ...], out_dim: int, mean: list[float], std: list[float]
    ) -> None:
        super().__init__()
        self.out_dim = int(out_dim)
        self._init_stats(len(mean))
        self.set_stats(mean, std)
        layers: list[nn.Module] = []
        c = 1
        for out in channels:
            layers += [nn.Conv2d(c, out, 3, stride=2, padding=1), nn.ReLU()]
            c = out
        self.conv = nn.Sequential(*layers)
        self.fc = nn.Sequential(
            nn.AdaptiveAvgPool2d((4, 2)), nn.Flatten(), nn.Linear(c * 8, out_dim), nn.ReLU()
        )

    def forward(self, mfcc: torch.Tensor) -> torch.Tensor:
        heard = (~is_silence(mfcc)).float().unsqueeze(1)
        return self.fc(self.conv(self.standardise(mfcc).unsqueeze(1))) * heard


class TaskFeatures(BaseFeaturesExtractor):
    """Features of ``image`` (NatureCNN), ``robot``, ``goal_intent`` (one-hot) and ``goal_sound``
    (MFCC CNN).

    Keys named ``label_*`` are left out of the network: they are supervision, not input.
    """

    def __init__(
        self,
        observation_space: gym.spaces.Dict,
        image_features: int = 128,
        sound_features: int = 64,
        sound_channels: tuple[int, ...] = (16, 32, 64),
        mfcc_mean: list[float] | None = None,
        mfcc_std: list[float] | None = None,
    ) -> None:
        super().__init__(observation_space, features_dim=1)
        spaces = observation_space.spaces
        self.image = NatureCNN(spaces["image"], features_dim=image_features)
        dim = image_features
        self.vector_keys = [k for k in ("robot", "goal_intent") if k in spaces]
        dim += sum(int(np.prod(spaces[k].shape)) for k in self.vector_keys)
        self.sound: SoundCNN | None = None
        if "goal_sound" in spaces:
            m = spaces["goal_sound"].shape[-1]
            self.sound = SoundCNN(
                tuple(sound_channels),
                sound_features,
                mfcc_mean if mfcc_mean is not None else [0.0] * m,
                mfcc_std if mfcc_std is not None else [1.0] * m,
            )
            dim += sound_features
        self._features_dim = dim

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        parts = [self.image(observations["image"])]
        parts += [observations[k].flatten(1) for k in self.vector_keys]
        if self.sound is not None:
            parts.append(self.sound(observations["goal_sound"]))
        return torch.cat(parts, dim=1)


class AuxPolicy(MultiInputActorCriticPolicy):
    """SB3's multi-input actor-critic plus auxiliary heads on the image and sound features.

    Args (beyond SB3's): ``n_view_classes`` (M + 1), ``n_goal_classes`` (M), and whether each
    head exists (``aux_view``, ``aux_goal``; the goal head needs a ``goal_sound`` input).
    """

    def __init__(
        self,
        *args: Any,
        n_view_classes: int = 1,
        n_goal_classes: int = 1,
        aux_view: bool = True,
        aux_goal: bool = False,
        **kwargs: Any,
    ) -> None:
        self.n_view_classes = int(n_view_classes)
        self.n_goal_classes = int(n_goal_classes)
        self.aux_view = bool(aux_view)
        self.aux_goal = bool(aux_goal)
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule: Any) -> None:
        # The heads exist before SB3 builds the optimizer, so it trains them too.
        fe = self.features_extractor
        assert isinstance(fe, TaskFeatures), "AuxPolicy needs the TaskFeatures extractor"
        self.view_head = (
            nn.Linear(fe.image.features_dim, self.n_view_classes) if self.aux_view else None
        )
        if self.aux_goal and fe.sound is None:
            raise ValueError("the goal-intent auxiliary loss needs the sound in the observation")
        self.goal_head = (
            nn.Linear(fe.sound.out_dim, self.n_goal_classes)
            if self.aux_goal and fe.sound is not None
            else None
        )
        super()._build(lr_schedule)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            n_view_classes=self.n_view_classes,
            n_goal_classes=self.n_goal_classes,
            aux_view=self.aux_view,
            aux_goal=self.aux_goal,
        )
        return data

    def aux_losses(self, obs: dict[str, torch.Tensor]) -> dict[str, tuple[torch.Tensor, float]]:
        """Cross-entropy and accuracy per head on the known labels of a batch.

        Returns ``{"view": (loss, acc), "goal": (loss, acc)}`` for the heads that exist and
        have at least one known label in the batch.
        """
        pre = preprocess_obs(obs, self.observation_space, normalize_images=self.normalize_images)
        assert isinstance(pre, dict)
        fe = self.features_extractor
        out: dict[str, tuple[torch.Tensor, float]] = {}
        heads = (
            ("view", self.view_head, lambda: fe.image(pre["image"])),
            ("goal", self.goal_head, lambda: fe.sound(pre["goal_sound"])),  # type: ignore[misc]
        )
        for name, head, feats in heads:
            if head is None:
                continue
            y = obs[LABEL_PREFIX + name].reshape(-1).long()
            known = y >= 0
            if not bool(known.any()):
                continue
            logits = head(feats())[known]
            out[name] = (
                F.cross_entropy(logits, y[known]),
                float((logits.argmax(1) == y[known]).float().mean()),
            )
        return out


class AuxPPO(PPO):
    """PPO with auxiliary classification losses (``aux_coefs``: head name -> weight).

    ``train`` runs SB3's PPO update, then ``aux_epochs`` passes over the same rollout that
    minimise ``sum_k coef_k * CE_k`` with the policy's optimizer and gradient clipping.
    """

    def __init__(
        self,
        *args: Any,
        aux_coefs: dict[str, float] | None = None,
        aux_epochs: int = 1,
        **kwargs: Any,
    ) -> None:
        self.aux_coefs = dict(aux_coefs or {})
        self.aux_epochs = int(aux_epochs)
        super().__init__(*args, **kwargs)

    def train(self) -> None:
        super().train()
        policy = self.policy
        assert isinstance(policy, AuxPolicy)
        if not any(self.aux_coefs.values()) or self.aux_epochs <= 0:
            return
        sums: dict[str, list[float]] = {}
        for _ in range(self.aux_epochs):
            for batch in self.rollout_buffer.get(self.batch_size):
                parts = policy.aux_losses(batch.observations)  # type: ignore[arg-type]
                terms = [
                    self.aux_coefs.get(k, 0.0) * loss
                    for k, (loss, _) in parts.items()
                    if self.aux_coefs.get(k, 0.0)
                ]
                if not terms:
                    continue
                loss = torch.stack(terms).sum()
                policy.optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(policy.parameters(), self.max_grad_norm)
                policy.optimizer.step()
                for k, (part, acc) in parts.items():
                    sums.setdefault(f"aux/{k}_loss", []).append(part.item())
                    sums.setdefault(f"aux/{k}_acc", []).append(acc)
        for k, v in sums.items():
            self.logger.record(k, float(np.mean(v)))


def make_aux_ppo(
    cfg: RLConfig,
    task: TaskRLConfig,
    venv: VecEnv,
    run_dir: Path,
    device: str,
    n_intents: int,
    *,
    aux_goal: bool,
    mfcc: tuple[list[float], list[float]] | None = None,
) -> AuxPPO:
    """A fresh :class:`AuxPPO` with :class:`TaskFeatures`, PPO settings from ``cfg.ppo``."""
    fe_kwargs: dict[str, Any] = {
        "image_features": task.image_features,
        "sound_features": task.sound_features,
        "sound_channels": tuple(task.sound_channels),
    }
    if mfcc is not None:
        fe_kwargs.update(mfcc_mean=mfcc[0], mfcc_std=mfcc[1])
    return new_ppo(
        cfg,
        venv,
        run_dir,
        device,
        {
            "features_extractor_class": TaskFeatures,
            "features_extractor_kwargs": fe_kwargs,
            "net_arch": head_arch(task.hidden),
            "n_view_classes": n_intents + 1,
            "n_goal_classes": n_intents,
            "aux_view": task.aux_image_coef > 0,
            "aux_goal": aux_goal and task.aux_sound_coef > 0,
        },
        cls=AuxPPO,
        policy=AuxPolicy,
        aux_coefs={"view": task.aux_image_coef, "goal": task.aux_sound_coef if aux_goal else 0.0},
        aux_epochs=task.aux_epochs,
    )
