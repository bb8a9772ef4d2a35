"""``difvar render``: record an episode of an env as a video or GIF (imageio)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console

console = Console()


def render(
    out: Annotated[Path, typer.Option(help="FILE.mp4 or FILE.gif")],
    env: str = "row",
    domain: str = "original",
    sounds: Annotated[str, typer.Option(help="sound set (default: the env's own)")] = "",
    policy: Annotated[str, typer.Option(help="'oracle' (scripted solver) or 'random'")] = "oracle",
    episodes: int = 1,
    seed: int = 0,
    size: int = 256,
) -> None:
    """Record episodes of an env (scripted solver or random actions) as a video."""
    import imageio.v2 as imageio

    from difvar.envs import make_env

    kwargs = {"domain": domain, "render_size": size}
    if sounds:
        kwargs["sounds"] = sounds
    e = make_env(env, **kwargs)
    frames = []
    successes = []
    for ep in range(episodes):
        e.reset(seed=seed + ep)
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
