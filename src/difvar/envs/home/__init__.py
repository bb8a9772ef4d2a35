"""Home (paper App. B.4; AI2-THOR's iTHOR living rooms in the paper): a mobile robot in
procedurally generated living rooms switches a floor lamp or a TV on or off, or finds a pillow.

AI2-THOR cannot run here (it downloads a Unity build and renders on a GPU), so difvar generates
its own living rooms from primitives, rendered by PyBullet's TinyRenderer:

* floor plans 201-230, each generated from a fixed seed (:func:`floor_plan`, :mod:`.plans`,
  furniture in :mod:`.furniture`): a room of 4-5 m x
  3.5-4.5 m with a floor lamp, a TV on a TV unit, a sofa with pillows, a coffee table, side
  tables and decorations (plants, shelves, rugs, paintings, vases, ...). Plans 201-220 are the
  ``original`` domain (train and test, as in the paper); plans 226-230 are the ``unseen`` domain:
  they use furniture styles, decorations, wall and floor finishes and a room arrangement that no
  original plan uses (plans 221-225 are spare, available through ``floor_plans=``);
* the agent follows the authors' iTHOR env: discrete MoveAhead / MoveBack / MoveLeft / MoveRight
  (0.25 m), RotateLeft / RotateRight (45 deg), ToggleOn / ToggleOff acting on the task object in
  view; an RGB camera with a 90 deg field of view at 1.35 m, pitched 10 deg down; objects count as
  "in view" as iTHOR's "visible": some visibility point of the object inside the camera frustum,
  within 1.5 m (the interaction distance) and not occluded (ray test);
* robot state M_t: a 9 x 9 local occupancy grid (0.25 m cells, +1 occupied, -1 free), centred on
  the agent and rotated with its heading, with noise (cells flip with probability 0.05 and get
  Gaussian noise of std 0.1), flattened to 81 values in [-1, 1];
* intents: floor lamp on, floor lamp off, TV on, TV off, find pillow. The task object starts in
  the opposite state (for "find pillow": no pillow in view). Success when the target state
  holds at the episode's last step (the episode runs its 50 steps, as in the paper; the toggles
  keep their state, so the agent must stay with a found pillow); "find pillow": a pillow in view
  (close). ``end_at_success=True`` ends the episode on the step the target state is reached
  (the behaviour before; docs/worlds.md says why it is no longer the default);
* current sound S_t, as in the authors' code: non-empty only when exactly one task object (type:
  the floor lamp, the TV, the pillows) is in view; it is the intent that object's state shows
  (lamp lit: "lamp on", lamp dark: "lamp off", likewise the TV; a pillow: "find pillow").

Episode length 50 (paper).

The package: :mod:`.layout` (constants, parts), :mod:`.furniture`, :mod:`.plans`,
:mod:`.navigation` (occupancy, moves, the pose lattice), :mod:`.visibility` (camera, what is in
view), :mod:`.solver` (the scripted solver's search) and :mod:`.env` (:class:`HomeEnv`).
"""

from __future__ import annotations

from difvar.envs.home.env import HomeEnv
from difvar.envs.home.furniture import TRAIN_STYLES, UNSEEN_STYLES, StyleSet
from difvar.envs.home.layout import (
    ACTION_NAMES,
    ALL_PLANS,
    DOMAIN_PLANS,
    FIND_PILLOW,
    GRID,
    LAMP_OFF,
    LAMP_ON,
    LOCAL_GRID,
    MOVE_AHEAD,
    MOVE_BACK,
    MOVE_LEFT,
    MOVE_RIGHT,
    N_HEADINGS,
    ROTATE_LEFT,
    ROTATE_RIGHT,
    TASK_OBJECTS,
    TOGGLE_OFF,
    TOGGLE_ON,
    TV_OFF,
    TV_ON,
    UNSEEN_PLANS,
    FloorPlan,
    Part,
)
from difvar.envs.home.navigation import OccupancyMap, can_move, heading_vector, move_target
from difvar.envs.home.plans import floor_plan
from difvar.envs.home.visibility import camera_for, in_frustum

__all__ = [
    "ACTION_NAMES",
    "ALL_PLANS",
    "DOMAIN_PLANS",
    "FIND_PILLOW",
    "GRID",
    "LAMP_OFF",
    "LAMP_ON",
    "LOCAL_GRID",
    "MOVE_AHEAD",
    "MOVE_BACK",
    "MOVE_LEFT",
    "MOVE_RIGHT",
    "N_HEADINGS",
    "ROTATE_LEFT",
    "ROTATE_RIGHT",
    "TASK_OBJECTS",
    "TOGGLE_OFF",
    "TOGGLE_ON",
    "TRAIN_STYLES",
    "TV_OFF",
    "TV_ON",
    "UNSEEN_PLANS",
    "UNSEEN_STYLES",
    "FloorPlan",
    "HomeEnv",
    "OccupancyMap",
    "Part",
    "StyleSet",
    "camera_for",
    "can_move",
    "floor_plan",
    "heading_vector",
    "in_frustum",
    "move_target",
]
