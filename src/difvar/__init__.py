"""difvar: Dif-VAR, a data-efficient visual-audio representation for voice-controlled robots.

The data flow is one-directional (see DESIGN.md):

``audio`` (sounds, MFCC) and ``envs`` (PyBullet worlds) know nothing of models;
``representation`` (Dif-VAR) knows nothing of RL; ``rl`` reads a representation only
through :class:`difvar.representation.RewardModel`.
"""

__version__ = "0.1.0"
