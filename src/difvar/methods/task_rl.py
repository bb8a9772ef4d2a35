"""PPO on the simulator's hand-tuned reward, with auxiliary classification losses.

Shared by the baselines that use the task reward instead of Dif-VAR's intrinsic one: E2E (raw
goal MFCC in the observation), ANR (the intent predicted by ASR + NLU, one-hot) and Oracle (the
ground-truth intent, one-hot).

* :class:`TaskObsVecEnv` turns a VecEnv of :class:`difvar.envs.CommandEnv` into the policy's
  observations (``image``, ``robot`` and ``sound`` or ``intent``) and adds the supervision of
  the auxiliary losses as two extra keys, ``label_view`` (intent of the current view, ``M`` =
  empty) and ``label_goal`` (intent of the goal command); ``-1`` = unknown (not trained on).
  They ride in the observation so SB3's rollout buffer stores them with the step they belong
  to; :class:`TaskFeatures` never reads them (the policy cannot see its labels), and at test
  time they are all ``-1``.
* :class:`AuxPPO` extends SB3's PPO: after each PPO update it minimises the auxiliary
  cross-entropy losses over the same rollout with the policy's optimizer.
* :func:`run_ppo` trains any PPO on a VecEnv into a run folder (checkpoints, resume, run.json).
"""

from __future__ import annotations

import hashlib
import shutil
from collections.abc import Callable
from dataclasses import dataclass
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
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecMonitor
from torch import nn

from difvar.config import (
    EvalConfig,
    FinetuneConfig,
    RLConfig,
    TaskRLConfig,
    load_config,
    save_config,
)
from difvar.envs import make_env
from difvar.methods.base import Method, run_config
from difvar.methods.labels import episodes_in, task_reward_labels
from difvar.representation.user_pairs import UserPairs
from difvar.rl.evaluate import run_episodes, summarize
from difvar.rl.train import POLICY_FILE, latest_checkpoint, learn_and_save
from difvar.rl.vec import make_vec_env
from difvar.utils import (
    PathLike,
    read_json,
    resolve_device,
    seed_everything,
    write_json,
)

LABEL_PREFIX = "label_"
UNKNOWN = -1


def mfcc_key(mfcc: np.ndarray) -> bytes:
    """A hash of one MFCC's bytes: envs draw goal sounds from finite banks, so it names a clip."""
    return hashlib.blake2b(
        np.ascontiguousarray(mfcc, np.float32).tobytes(), digest_size=16
    ).digest()


class GoalLabeler:
    """The simulator's knowledge of what a goal command means: MFCC -> intent id.

    Built from the env's goal bank (the clips its goals are drawn from), so any goal
    observation is looked up exactly.

    Args:
        features: ``(N, l, m)`` MFCC of the goal clips; labels: ``(N,)`` their intent ids.
    """

    def __init__(self, features: np.ndarray, labels: np.ndarray) -> None:
        self._table = {mfcc_key(f): int(y) for f, y in zip(features, labels, strict=True)}

    def __call__(self, sounds: np.ndarray) -> np.ndarray:
        """``(K, l, m)`` MFCC -> ``(K,)`` intent ids."""
        out = np.empty(len(sounds), np.int64)
        for i, s in enumerate(sounds):
            y = self._table.get(mfcc_key(s))
            if y is None:
                raise KeyError(
                    "goal MFCC not in the env's goal bank: the labeler must be built from the "
                    "same sound set, domain and goal_sounds as the env"
                )
            out[i] = y
        return out


IntentFn = Callable[[np.ndarray], np.ndarray]


class TaskObsVecEnv(VecEnvWrapper):
    """Policy observations for task-reward baselines; the env's reward is kept as it is.

    Args:
        venv: VecEnv of CommandEnvs (``image``, ``robot``, ``sound``; infos with ``intent``).
        n_intents: M.
        goal_labeler: goal MFCC -> true intent (for ``label_goal``).
        sound: include the goal MFCC as ``sound`` (E2E).
        intent_fn: goal MFCC ``(K, l, m)`` -> intent ids ``(K,)`` shown to the policy as a
            one-hot ``intent`` (Oracle: the truth, ANR: ASR + NLU); ``None``: no such key.
        with_labels: fill ``label_*`` (training); ``False``: all ``-1`` (testing).

    The label of the first observation of an auto-reset episode is unknown (-1): a VecEnv
    does not return reset infos from ``step``, and nothing is guessed.
    """

    def __init__(
        self,
        venv: VecEnv,
        n_intents: int,
        goal_labeler: GoalLabeler,
        *,
        sound: bool = False,
        intent_fn: IntentFn | None = None,
        with_labels: bool = True,
    ) -> None:
        space = venv.observation_space
        if not isinstance(space, gym.spaces.Dict) or not {"image", "robot", "sound"} <= set(
            space.spaces
        ):
            raise ValueError("TaskObsVecEnv needs Dict observations with image, robot and sound")
        m = int(n_intents)
        spaces: dict[str, gym.spaces.Space] = {"image": space["image"], "robot": space["robot"]}
        if sound:
            spaces["sound"] = space["sound"]
        if intent_fn is not None:
            spaces["intent"] = gym.spaces.Box(0.0, 1.0, (m,), np.float32)
        spaces[LABEL_PREFIX + "view"] = gym.spaces.Box(UNKNOWN, m, (1,), np.float32)
        spaces[LABEL_PREFIX + "goal"] = gym.spaces.Box(UNKNOWN, m, (1,), np.float32)
        super().__init__(venv, observation_space=gym.spaces.Dict(spaces))
        self.n_intents = m
        self.goal_labeler = goal_labeler
        self.sound = sound
        self.intent_fn = intent_fn
        self.with_labels = with_labels
        n = self.num_envs
        self._intent = np.zeros((n, m), np.float32)
        self._goal = np.full(n, UNKNOWN, np.int64)

    def _episode_start(self, idx: np.ndarray, sounds: np.ndarray) -> None:
        """Cache the goal label and the intent shown to the policy for new episodes."""
        if not len(idx):
            return
        if self.with_labels:
            self._goal[idx] = self.goal_labeler(sounds)
        if self.intent_fn is not None:
            ids = np.asarray(self.intent_fn(sounds), np.int64)
            self._intent[idx] = np.eye(self.n_intents, dtype=np.float32)[ids]

    def _obs(
        self,
        image: np.ndarray,
        robot: np.ndarray,
        sound: np.ndarray,
        view: np.ndarray,
        goal: np.ndarray,
        intent: np.ndarray,
    ) -> dict[str, np.ndarray]:
        out = {"image": image, "robot": robot}
        if self.sound:
            out["sound"] = sound
        if self.intent_fn is not None:
            out["intent"] = intent.copy()
        known = self.with_labels
        out[LABEL_PREFIX + "view"] = (view if known else np.full_like(view, UNKNOWN)).astype(
            np.float32
        )[:, None]
        out[LABEL_PREFIX + "goal"] = (goal if known else np.full_like(goal, UNKNOWN)).astype(
            np.float32
        )[:, None]
        return out

    def reset(self) -> dict[str, np.ndarray]:  # type: ignore[override]
        obs = self.venv.reset()
        assert isinstance(obs, dict)
        infos = getattr(self.venv, "reset_infos", None) or [{} for _ in range(self.num_envs)]
        view = np.array([int(i.get("intent", UNKNOWN)) for i in infos], np.int64)
        self._episode_start(np.arange(self.num_envs), obs["sound"])
        return self._obs(obs["image"], obs["robot"], obs["sound"], view, self._goal, self._intent)

    def step_wait(
        self,
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, list[dict[str, Any]]]:  # type: ignore[override]
        obs, reward, dones, infos = self.venv.step_wait()
        assert isinstance(obs, dict)
        view = np.array([int(info["intent"]) for info in infos], np.int64)
        done_idx = np.flatnonzero(dones)
        for i in done_idx:  # the final observation of the finished episode, in policy space
            term = infos[i]["terminal_observation"]
            one = self._obs(
                term["image"][None],
                term["robot"][None],
                term["sound"][None],
                view[i : i + 1],
                self._goal[i : i + 1],
                self._intent[i : i + 1],
            )
            infos[i]["terminal_observation"] = {k: v[0] for k, v in one.items()}
            view[i] = UNKNOWN
        self._episode_start(done_idx, obs["sound"][done_idx])
        policy_obs = self._obs(
            obs["image"], obs["robot"], obs["sound"], view, self._goal, self._intent
        )
        return policy_obs, reward, dones, infos


class SoundCNN(nn.Module):
    """A small CNN on a standardised MFCC ``(N, l, m)`` -> ``(N, out_dim)`` (E2E's sound branch).

    ``mfcc_mean`` / ``mfcc_std`` (per coefficient, from the training sounds) are buffers.
    """

    def __init__(
        self, channels: tuple[int, ...], out_dim: int, mean: list[float], std: list[float]
    ) -> None:
        super().__init__()
        self.out_dim = int(out_dim)
        self.register_buffer("mfcc_mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer(
            "mfcc_std", torch.as_tensor(np.maximum(std, 1e-3), dtype=torch.float32)
        )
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
        silent = mfcc.flatten(1).abs().amax(1, keepdim=True) == 0
        x = (mfcc - self.mfcc_mean) / self.mfcc_std
        return self.fc(self.conv(x.unsqueeze(1))) * (~silent).float()


class TaskFeatures(BaseFeaturesExtractor):
    """Features of ``image`` (NatureCNN), ``robot``, ``intent`` (one-hot) and ``sound`` (MFCC CNN).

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
        self.vector_keys = [k for k in ("robot", "intent") if k in spaces]
        dim += sum(int(np.prod(spaces[k].shape)) for k in self.vector_keys)
        self.sound: SoundCNN | None = None
        if "sound" in spaces:
            m = spaces["sound"].shape[-1]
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
            parts.append(self.sound(observations["sound"]))
        return torch.cat(parts, dim=1)


class AuxPolicy(MultiInputActorCriticPolicy):
    """SB3's multi-input actor-critic plus auxiliary heads on the image and sound features.

    Args (beyond SB3's): ``n_view_classes`` (M + 1), ``n_goal_classes`` (M), and whether each
    head exists (``aux_view``, ``aux_goal``; the goal head needs a ``sound`` input).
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
            ("goal", self.goal_head, lambda: fe.sound(pre["sound"])),  # type: ignore[misc]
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


@dataclass
class EnvFacts:
    """What the task-reward baselines need to know of an env before building its VecEnv."""

    n_intents: int
    episode_length: int
    labeler: GoalLabeler
    mfcc_mean: list[float]
    mfcc_std: list[float]


def probe_env(env_name: str, env_kwargs: dict[str, Any]) -> EnvFacts:
    """Build one env to read M, T, its goal bank (labeler) and the goal sounds' MFCC statistics."""
    env = make_env(env_name, **env_kwargs)
    try:
        f = env.goal_bank.features
        return EnvFacts(
            n_intents=int(env.n_intents),
            episode_length=int(env.episode_length),
            labeler=GoalLabeler(f, env.goal_bank.labels),
            mfcc_mean=f.mean(axis=(0, 1)).tolist(),
            mfcc_std=f.std(axis=(0, 1)).tolist(),
        )
    finally:
        env.close()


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
    ppo = cfg.ppo
    fe_kwargs: dict[str, Any] = {
        "image_features": task.image_features,
        "sound_features": task.sound_features,
        "sound_channels": tuple(task.sound_channels),
    }
    if mfcc is not None:
        fe_kwargs.update(mfcc_mean=mfcc[0], mfcc_std=mfcc[1])
    return AuxPPO(
        AuxPolicy,
        venv,
        aux_coefs={"view": task.aux_image_coef, "goal": task.aux_sound_coef if aux_goal else 0.0},
        aux_epochs=task.aux_epochs,
        learning_rate=ppo.learning_rate,
        n_steps=ppo.n_steps,
        batch_size=ppo.batch_size,
        n_epochs=ppo.n_epochs,
        gamma=ppo.gamma,
        gae_lambda=ppo.gae_lambda,
        clip_range=ppo.clip_range,
        ent_coef=ppo.ent_coef,
        vf_coef=ppo.vf_coef,
        max_grad_norm=ppo.max_grad_norm,
        target_kl=ppo.target_kl,
        policy_kwargs={
            "features_extractor_class": TaskFeatures,
            "features_extractor_kwargs": fe_kwargs,
            "net_arch": {"pi": [task.hidden], "vf": [task.hidden]},
            "n_view_classes": n_intents + 1,
            "n_goal_classes": n_intents,
            "aux_view": task.aux_image_coef > 0,
            "aux_goal": aux_goal and task.aux_sound_coef > 0,
        },
        tensorboard_log=str(run_dir / "tb"),
        seed=cfg.seed,
        device=device,
        verbose=0,
    )


def run_ppo(
    cfg: RLConfig,
    run_dir: Path,
    venv: VecEnv,
    new_model: Callable[[VecEnv], PPO],
    ppo_cls: type[PPO] = PPO,
    *,
    init_policy: Path | None = None,
    custom_objects: dict[str, Any] | None = None,
    domain: str = "original",
    progress: bool = True,
    extra_run_info: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Train a PPO on ``venv`` (wrapped in a VecMonitor here) for ``cfg.steps`` env steps.

    Like :func:`difvar.rl.train.train_rl` for any observation / reward: saves ``config.yaml``,
    periodic ``checkpoints/``, ``policy.zip`` and ``run.json`` (steps, wall time, training
    success curve); resumes from the newest checkpoint; ``init_policy`` continues a trained
    policy (fine-tuning), with ``custom_objects`` replacing saved settings (e.g. ``n_steps``).
    ``venv`` is closed at the end.
    """
    run = Path(run_dir)
    run.mkdir(parents=True, exist_ok=True)
    save_config(cfg, run / "config.yaml")
    seed_everything(cfg.seed)
    torch.set_num_threads(cfg.torch_threads)
    device = resolve_device(cfg.device)
    env = VecMonitor(venv)
    resume = latest_checkpoint(run)
    try:
        if resume is not None:
            model = ppo_cls.load(
                resume,
                env=env,
                device=device,
                custom_objects=custom_objects,
                tensorboard_log=str(run / "tb"),
            )
        elif init_policy is not None:
            model = ppo_cls.load(
                init_policy,
                env=env,
                device=device,
                custom_objects=custom_objects,
                tensorboard_log=str(run / "tb"),
            )
            model.num_timesteps = 0
        else:
            model = new_model(env)
        curve, remaining, wall = learn_and_save(
            model, cfg, run, resumed=resume is not None, progress=progress
        )
    finally:
        env.close()
    prev = read_json(run / "run.json") if (run / "run.json").is_file() else {}
    points = prev.get("curve", []) + curve.points
    info = {
        "method": cfg.method,
        "env": cfg.env,
        "sounds": cfg.sounds,
        "domain": domain,
        "steps": int(model.num_timesteps),
        "wall_seconds": round(prev.get("wall_seconds", 0.0) + wall, 1),
        "steps_per_second": round(remaining / wall, 1)
        if remaining and wall > 0
        else prev.get("steps_per_second"),
        "final_train_success_rate": points[-1]["success_rate"] if points else None,
        "curve": points,
        **(extra_run_info or {}),
    }
    write_json(run / "run.json", info)
    return info


def count_parameters(module: nn.Module) -> int:
    """Number of trainable parameters."""
    return int(sum(p.numel() for p in module.parameters() if p.requires_grad))


def label_budget_steps(
    budget: int, n_envs: int, labels_of: Callable[[int, int], int]
) -> tuple[int, int]:
    """The most env steps (a multiple of the env count) whose labels fit in ``budget``.

    ``labels_of(steps, n_envs)`` is the label usage of ``steps`` total env steps on ``n_envs``
    envs. Returns ``(steps, n_envs)``; fewer envs are used when the budget is below one step of all
    envs. Raises ``ValueError`` when not even one env step fits.
    """
    envs = int(n_envs)
    while envs > 1 and labels_of(envs, envs) > budget:
        envs -= 1
    if labels_of(envs, envs) > budget:
        raise ValueError(
            f"a label budget of {budget} does not pay for one env step "
            f"({labels_of(1, 1)} labels for one step): give more pairs"
        )
    lo, hi = 1, max(1, budget)  # rounds of `envs` steps; labels_of is non-decreasing
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if labels_of(mid * envs, envs) <= budget:
            lo = mid
        else:
            hi = mid - 1
    return lo * envs, envs


# ---------------------------------------------------------------------- the method interface


def _no_fresh_policy(env: VecEnv) -> PPO:
    raise RuntimeError("fine-tuning continues a trained policy; none was given")


TASK_CONFIG_FILE = "task-rl.yaml"


class TaskRLMethod(Method):
    """A baseline trained by PPO on the simulator's reward (see the module docstring).

    Subclasses set ``sound_input`` (the goal MFCC is an input), ``aux_goal`` (the goal-intent
    auxiliary loss) and override :meth:`intent_fn` (what intent, if any, the policy is told)
    and :meth:`prepare` (work before RL, e.g. ANR's ASR and NLU).
    """

    sound_input: bool = False
    aux_goal: bool = False
    artifacts: tuple[str, ...] = ()  # files of a run that a fine-tuned run needs too

    def __init__(self, task: TaskRLConfig | None = None) -> None:
        self.task = task or TaskRLConfig()

    # ----------------------------------------------------------------- hooks
    def prepare(self, cfg: RLConfig, run: Path, progress: bool) -> dict[str, Any]:
        """Work before RL; returns entries for ``run.json``."""
        return {}

    def intent_fn(
        self, run: Path, rl: RLConfig, env_kwargs: dict[str, Any], facts: EnvFacts, mode: str
    ) -> IntentFn | None:
        """The intent shown to the policy (``mode``: ``train``, ``finetune`` or ``test``)."""
        return None

    def intent_is_label(self, mode: str) -> bool:
        """Whether the intent the policy is told in ``mode`` is a ground-truth label."""
        return False

    # ----------------------------------------------------------------- helpers
    @staticmethod
    def env_kwargs(
        rl: RLConfig, domain: str, overrides: dict[str, Any] | None = None
    ) -> dict[str, Any]:
        return {
            "sounds": rl.sounds,
            "domain": domain,
            "image_size": rl.image_size,
            **rl.env_kwargs,
            **(overrides or {}),
        }

    def task_config(self, run: Path) -> TaskRLConfig:
        f = run / TASK_CONFIG_FILE
        return load_config(TaskRLConfig, f) if f.is_file() else self.task

    def labels(
        self, steps: int, n_envs: int, facts: EnvFacts, mode: str, extra: int = 0
    ) -> dict[str, Any]:
        """Label usage of ``steps`` env steps (see :func:`.labels.task_reward_labels`)."""
        task = self.task
        one_hot = (
            1 if (task.aux_image_coef > 0 or (self.aux_goal and task.aux_sound_coef > 0)) else 0
        )
        intents = (
            episodes_in(steps, n_envs, facts.episode_length)
            if self.intent_is_label(mode) or (self.aux_goal and task.aux_sound_coef > 0)
            else 0
        )
        return task_reward_labels(
            steps, one_hot_per_step=one_hot, intent_labels=intents, nlu_labels=extra
        )

    def _venv(
        self,
        run: Path,
        rl: RLConfig,
        domain: str,
        mode: str,
        *,
        overrides: dict[str, Any] | None = None,
        per_intent: bool = False,
        seed: int | None = None,
    ) -> tuple[TaskObsVecEnv, EnvFacts]:
        kwargs = self.env_kwargs(rl, domain, overrides)
        facts = probe_env(rl.env, kwargs)
        n = facts.n_intents if per_intent else rl.n_envs
        venv = make_vec_env(
            rl.env,
            n,
            rl.seed if seed is None else seed,
            "dummy" if per_intent else rl.vec_env,
            kwargs,
            [{"goal_intent": i} for i in range(n)] if per_intent else None,
        )
        wrapped = TaskObsVecEnv(
            venv,
            facts.n_intents,
            facts.labeler,
            sound=self.sound_input,
            intent_fn=self.intent_fn(run, rl, kwargs, facts, mode),
            with_labels=mode != "test",
        )
        return wrapped, facts

    # ----------------------------------------------------------------- Method API
    def train(
        self,
        cfg: RLConfig,
        run_dir: PathLike,
        *,
        rep: PathLike | None = None,
        progress: bool = True,
    ) -> dict[str, Any]:
        """PPO on the task reward in the original domain (``rep`` is not used)."""
        run = Path(run_dir)
        run.mkdir(parents=True, exist_ok=True)
        cfg = cfg.model_copy(update={"method": self.name})
        save_config(self.task, run / TASK_CONFIG_FILE)
        prep = self.prepare(cfg, run, progress)
        venv, facts = self._venv(run, cfg, "original", "train")
        device = resolve_device(cfg.device)
        mfcc = (facts.mfcc_mean, facts.mfcc_std) if self.sound_input else None
        info = run_ppo(
            cfg,
            run,
            venv,
            lambda env: make_aux_ppo(
                cfg, self.task, env, run, device, facts.n_intents, aux_goal=self.aux_goal, mfcc=mfcc
            ),
            AuxPPO,
            progress=progress,
            extra_run_info=prep,
        )
        info["label_usage"] = self.labels(
            info["steps"], cfg.n_envs, facts, "train", int(prep.get("nlu_labels", 0))
        )
        write_json(run / "run.json", info)
        return info

    def finetune(
        self,
        run_dir: PathLike,
        pairs: UserPairs,
        out_dir: PathLike,
        cfg: FinetuneConfig,
        *,
        goal_sounds: tuple[np.ndarray, np.ndarray] | None = None,
        progress: bool = True,
    ) -> dict[str, Any]:
        """App. F: continue PPO in ``cfg.domain`` with the simulator's reward and labels.

        The user's pairs are not used as data (this method cannot learn from (I, S) pairs);
        they set the label budget: training stops when the rewards, one-hot labels and
        ground-truth intents it consumed would exceed ``len(pairs)`` labels.
        """
        run, out = Path(run_dir), Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        rl = run_config(run)
        self.task = self.task_config(run)
        overrides = {"goal_sounds": goal_sounds} if goal_sounds is not None else None
        facts = probe_env(rl.env, self.env_kwargs(rl, cfg.domain, overrides))
        budget = len(pairs)
        steps, envs = label_budget_steps(
            budget,
            cfg.n_envs,
            lambda s, n: self.labels(s, n, facts, "finetune")["total"],
        )
        saved = PPO.load(run / POLICY_FILE, device="cpu")
        n_steps = steps // envs
        custom = {"n_steps": n_steps, "batch_size": max(1, min(int(saved.batch_size), steps))}
        del saved
        rl_ft = rl.model_copy(
            update={
                "steps": steps,
                "n_envs": envs,
                "seed": cfg.seed,
                "device": cfg.device,
                "method": self.name,
                "checkpoint_every": max(steps, 1),
            }
        )
        for name in (TASK_CONFIG_FILE, *self.artifacts):
            if (run / name).is_file():
                shutil.copyfile(run / name, out / name)
        venv, _ = self._venv(out, rl_ft, cfg.domain, "finetune", overrides=overrides)
        write_json(
            out / "finetune.json",
            {"config": cfg.model_dump(), "label_budget": budget, "rl_steps": steps, "n_envs": envs},
        )
        info = run_ppo(
            rl_ft,
            out,
            venv,
            _no_fresh_policy,
            AuxPPO,
            init_policy=run / POLICY_FILE,
            custom_objects=custom,
            domain=cfg.domain,
            progress=progress,
            extra_run_info={"finetuned_from": str(run)},
        )
        info["label_usage"] = self.labels(info["steps"], envs, facts, "finetune")
        write_json(out / "run.json", info)
        return info

    def evaluate_run(self, run_dir: Path, cfg: EvalConfig, progress: bool = True) -> dict[str, Any]:
        rl = run_config(run_dir)
        self.task = self.task_config(run_dir)
        model = AuxPPO.load(run_dir / POLICY_FILE, device=resolve_device("auto"))
        per_intent: dict[str, list[bool]] = {}
        extra: dict[str, Any] = {}
        for s in range(cfg.seeds):
            venv, facts = self._venv(
                run_dir,
                rl,
                cfg.domain,
                "test",
                overrides={"voices": cfg.voices},
                per_intent=True,
                seed=cfg.seed + 1000 * s,
            )
            names = list(venv.get_attr("intent_names", [0])[0])
            with torch.inference_mode():
                res = run_episodes(
                    venv,
                    lambda o: model.predict(o, deterministic=cfg.deterministic)[0],
                    cfg.episodes_per_intent,
                )
            venv.close()
            for i, flags in enumerate(res):
                per_intent.setdefault(names[i], []).extend(flags)
        info = read_json(run_dir / "run.json") if (run_dir / "run.json").is_file() else {}
        extra = {"sounds": rl.sounds, "steps": int(info.get("steps", 0))}
        extra.update({k: v for k, v in info.items() if k.startswith("asr_nlu")})
        return summarize(per_intent, cfg, rl.env, self.name, extra)
