"""``difvar render``: record an episode of an env as a video or GIF (imageio)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import typer
from rich.console import Console

from difvar.audio.cli import sound_set_option
from difvar.audio.corpora import SoundSetName
from difvar.config import CollectConfig, Domain, EnvName
from difvar.envs.options import env_option_flag, world_options
from difvar.options import config_option

console = Console()


def render(
    out: Annotated[Path, typer.Option(help="FILE.mp4 or FILE.gif")],
    env: EnvName = config_option(CollectConfig, "env"),
    domain: Domain = config_option(CollectConfig, "domain", help="the place"),
    sounds: SoundSetName | None = sound_set_option(CollectConfig),
    sounds_dir: Annotated[
        Path | None, typer.Option(help="corpus folder, if not data/sounds/<sounds>")
    ] = None,
    intent: Annotated[
        int | None, typer.Option(help="goal intent id (default: episode ep has intent ep mod M)")
    ] = None,
    policy: Annotated[
        Literal["oracle", "random"], typer.Option(help="the scripted solver or random actions")
    ] = "oracle",
    episodes: int = 1,
    seed: int = 0,
    size: int = 256,
    env_option: list[str] | None = env_option_flag("camera_view=side (row-real)"),
) -> None:
    """Record episodes of an env (scripted solver or random actions) as a video."""
    import imageio.v2 as imageio

    from difvar.envs import make_env

    if out.suffix not in (".gif", ".mp4"):
        raise typer.BadParameter(f"{out}: write a .gif or an .mp4")
    options = world_options(env, env_option or [])
    kwargs: dict = {"domain": domain, "render_size": size, **options}
    if sounds:
        kwargs["sounds"] = sounds
    if sounds_dir is not None:
        kwargs["sounds_dir"] = sounds_dir
    try:
        e = make_env(env, **kwargs)
    except FileNotFoundError as exc:
        raise typer.BadParameter(str(exc)) from exc
    except (TypeError, ValueError) as exc:  # a world option's value
        raise typer.BadParameter(f"--env-option: {exc}") from exc
    if intent is not None and not 0 <= intent < e.n_intents:
        e.close()
        raise typer.BadParameter(f"intent must be in [0, {e.n_intents}), got {intent}")
    e.action_space.seed(seed)
    frames = []
    successes = []
    for ep in range(episodes):
        goal = intent if intent is not None else ep % e.n_intents
        e.reset(seed=seed + ep, options={"goal": goal})
        frames.append(e.render())
        truncated = terminated = False
        info: dict = {}
        while not (truncated or terminated):
            action = e.oracle_action() if policy == "oracle" else e.action_space.sample()
            _, _, terminated, truncated, info = e.step(action)
            frames.append(e.render())
        successes.append(bool(info.get("is_success")))
    e.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix == ".gif":
        imageio.mimsave(out, [np.asarray(f) for f in frames], duration=1 / 10, loop=0)
    else:
        try:
            imageio.mimsave(out, frames, fps=10)
        except (ValueError, RuntimeError) as exc:
            raise typer.BadParameter(
                f"{out}: cannot write video ({exc}); install imageio-ffmpeg or use .gif"
            ) from exc
    console.print(f"wrote {len(frames)} frames to {out}; success {sum(successes)}/{episodes}")
