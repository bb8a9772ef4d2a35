"""PyBullet for the worlds: the module imported once without its banner, and a quiet client.

The C extension prints ``pybullet build time: ...`` when it is imported (here inside
:func:`~difvar.utils.quiet_output`), and ``argv[0]=`` each time ``connect`` is given an
``options`` string (``pybullet_utils``' ``BulletClient`` always passes one; :class:`DirectClient`
passes none). Env code takes :data:`p` and :class:`DirectClient` from here, so that a command
prints what it does and not the simulator's noise, in the main process and in env workers.
"""

from __future__ import annotations

import os

from difvar.utils import quiet_output

with quiet_output():
    import pybullet as p

from pybullet_utils import bullet_client  # noqa: E402 - after the quiet import of pybullet


class DirectClient(bullet_client.BulletClient):
    """``pybullet_utils``' client of a new headless (``DIRECT``) simulation, connected without an
    ``options`` string (which would make the extension print ``argv[0]=``)."""

    def __init__(self) -> None:
        self._shapes: dict = {}
        self._pid = os.getpid()
        self._client = p.connect(p.DIRECT)


__all__ = ["DirectClient", "p"]
