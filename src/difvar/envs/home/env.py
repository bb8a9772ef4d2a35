"""The Home env: a mobile robot in a generated living room, :class:`HomeEnv` (see
:mod:`difvar.envs.home`).

The env loads a floor plan into PyBullet (one static body per part, plus floor, walls and
ceiling), moves the agent on the plan's occupancy map, toggles the lamp and the TV (recolouring
the shade and the screen), labels each view by the task objects it shows, and draws starts and
pair-collection poses from the plan's reachable lattice.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from difvar.envs.base import Camera, CommandEnv
from difvar.envs.home.layout import (
    ACTION_NAMES,
    ALL_PLANS,
    CAMERA_HEIGHT,
    DOMAIN_PLANS,
    FIND_PILLOW,
    GRID,
    LAMP_OFF,
    LAMP_ON,
    LOCAL_GRID,
    MOVE_AHEAD,
    MOVE_BACK,
    MOVE_LEFT,
    MOVE_OFFSETS,
    MOVE_RIGHT,
    N_HEADINGS,
    OCC_FLIP_P,
    OCC_NOISE_STD,
    REWARD_STEP,
    REWARD_TARGET_IN_VIEW,
    ROTATE_LEFT,
    ROTATE_RIGHT,
    SCREEN_OFF_RGBA,
    SCREEN_ON_RGBA,
    SHADE_ON_RGBA,
    TASK_OBJECTS,
    TOGGLE_OFF,
    TOGGLE_ON,
    TV_OFF,
    TV_ON,
    WALL_HEIGHT,
    WALL_T,
    Part,
    shaded,
)
from difvar.envs.home.navigation import OccupancyMap, can_move, heading_vector, move_target
from difvar.envs.home.plans import floor_plan
from difvar.envs.home.solver import PlanCache, distance_field, pose_distance
from difvar.envs.home.visibility import build_bodies, camera_for, in_frustum, visibility_points


class HomeEnv(CommandEnv):
    """The Home task. See :mod:`difvar.envs.home`; extra args beyond :class:`CommandEnv`:

    Args:
        floor_plans: plans to draw from (default: the domain's, 201-220 or 226-230).
        end_at_success: end the episode (``terminated``) on the step the goal is reached.
            Default False, as in the paper (Sec. 3.1: an episode runs until ``t`` exceeds
            ``T``): the agent must keep the goal's state (a lit lamp, a pillow in view) until
            the end, where success is judged. With termination, a success pays Dif-VAR's
            reward once while a view the reward mistakes for the goal pays on every step, so
            PPO learns to prefer the mistake (docs/worlds.md, "Home: why it did not learn").
        visit_memory: M_t also holds where the robot has looked this episode, in the same local
            grid as the occupancy (:meth:`local_visits`): the robot's odometry, which a real
            base has, as a memory of the places and directions it has already seen, so the
            policy need not walk in loops. ``robot`` is then ``(162,)``: occupancy, then visits.

    With ``action_feedback`` (:class:`CommandEnv`) an action did something when it moved or
    turned the robot or toggled an object; a move into a wall or furniture, or a toggle with
    nothing to toggle in view, did nothing (iTHOR's ``lastActionSuccess``).
    """

    intent_names = ("floor lamp on", "floor lamp off", "TV on", "TV off", "find pillow")
    robot_dim = LOCAL_GRID * LOCAL_GRID

    def __init__(
        self,
        sounds: str = "fsc",
        domain: str = "original",
        image_size: int = 64,
        episode_length: int = 50,
        floor_plans: tuple[int, ...] | list[int] | None = None,
        end_at_success: bool = False,
        visit_memory: bool = False,
        **kwargs: Any,
    ) -> None:
        self.visit_memory = bool(visit_memory)
        self.robot_dim = LOCAL_GRID * LOCAL_GRID * (2 if self.visit_memory else 1)
        self._visits: dict[tuple[int, int], int] = {}
        if domain not in DOMAIN_PLANS:
            raise ValueError(f"domain must be one of {tuple(DOMAIN_PLANS)}, got {domain!r}")
        plans = tuple(floor_plans) if floor_plans is not None else DOMAIN_PLANS[domain]
        bad = [p_ for p_ in plans if p_ not in ALL_PLANS]
        if not plans or bad:
            raise ValueError(f"floor_plans must be non-empty, within 201..230; bad: {bad}")
        self.floor_plans = plans
        self.end_at_success = bool(end_at_success)
        self.action_space = gym.spaces.Discrete(len(ACTION_NAMES))
        self.camera = camera_for(np.array([1.0, 1.0]), 0)
        self._plan_id: int | None = None
        self._bodies: list[int] = []
        self._cache: dict[int, PlanCache] = {}
        self._shape_cache: dict[tuple, tuple[int, int]] = {}
        self._pos = np.zeros(2)
        self._heading = 0
        self._on = {"lamp": False, "tv": False}
        super().__init__(sounds, domain, image_size, episode_length, **kwargs)

    # ----------------------------------------------------------------- scene
    def _build_scene(self) -> None:
        self._load_plan(self.floor_plans[0])

    def _shape(self, part: Part, collide: bool) -> tuple[int, int]:
        """Cached (visual, collision) shape ids of a primitive."""
        key = (part.shape, part.size, part.rgba, collide)
        if key in self._shape_cache:
            return self._shape_cache[key]
        c = self.client
        if part.shape == "box":
            half = [s / 2 for s in part.size]
            vis = c.createVisualShape(c.GEOM_BOX, halfExtents=half, rgbaColor=list(part.rgba))
            col = c.createCollisionShape(c.GEOM_BOX, halfExtents=half) if collide else -1
        elif part.shape == "cylinder":
            r, h = part.size[0], part.size[1]
            vis = c.createVisualShape(
                c.GEOM_CYLINDER, radius=r, length=h, rgbaColor=list(part.rgba)
            )
            col = c.createCollisionShape(c.GEOM_CYLINDER, radius=r, height=h) if collide else -1
        else:
            r = part.size[0]
            vis = c.createVisualShape(c.GEOM_SPHERE, radius=r, rgbaColor=list(part.rgba))
            col = c.createCollisionShape(c.GEOM_SPHERE, radius=r) if collide else -1
        self._shape_cache[key] = (vis, col)
        return vis, col

    def _load_plan(self, plan: int) -> None:
        """Replace the room in the PyBullet world by floor plan ``plan``."""
        if plan == self._plan_id:
            return
        c = self.client
        for b in self._bodies:
            c.removeBody(b)
        self._bodies = []
        fp = floor_plan(plan)
        self.plan = fp
        w, d = fp.width, fp.depth
        shell = [
            Part("box", (w / 2, d / 2, -0.01), (w, d, 0.02), fp.floor_rgba),
            Part("box", (w / 2, d / 2, WALL_HEIGHT + 0.01), (w, d, 0.02), fp.ceiling_rgba),
            Part(
                "box", (w / 2, -WALL_T / 2, WALL_HEIGHT / 2), (w, WALL_T, WALL_HEIGHT), fp.wall_rgba
            ),
            Part(
                "box",
                (w / 2, d + WALL_T / 2, WALL_HEIGHT / 2),
                (w, WALL_T, WALL_HEIGHT),
                fp.wall_rgba,
            ),
            Part(
                "box",
                (-WALL_T / 2, d / 2, WALL_HEIGHT / 2),
                (WALL_T, d, WALL_HEIGHT),
                shaded(fp.wall_rgba, 0.93),
            ),
            Part(
                "box",
                (w + WALL_T / 2, d / 2, WALL_HEIGHT / 2),
                (WALL_T, d, WALL_HEIGHT),
                shaded(fp.wall_rgba, 0.93),
            ),
        ]
        for part in shell:
            vis, _ = self._shape(part, collide=False)
            self._bodies.append(c.createMultiBody(0, -1, vis, list(part.center)))
        bodies, owners = build_bodies(c, fp, visuals=lambda part: self._shape(part, True))
        self._bodies += bodies
        self._role_bodies: dict[str, list[int]] = {"shade": [], "screen": []}
        for part, body in zip(fp.parts, bodies, strict=True):
            if part.role in self._role_bodies:
                self._role_bodies[part.role].append(body)
        self._shade_off_rgba = next(p_.rgba for p_ in fp.parts if p_.role == "shade")
        self._vis_points = visibility_points(fp)
        self._vis_owner = {o: np.array(sorted(b)) for o, b in owners.items()}
        # The same, concatenated over the task objects (one ray batch per step); owner ids
        # padded with -2 (no body) to a rectangle.
        self._all_points = np.vstack([self._vis_points[o] for o in TASK_OBJECTS])
        self._all_obj = np.concatenate(
            [np.full(len(self._vis_points[o]), i) for i, o in enumerate(TASK_OBJECTS)]
        )
        width = max(len(v) for v in self._vis_owner.values())
        owner_rows = np.full((len(TASK_OBJECTS), width), -2)
        for i, o in enumerate(TASK_OBJECTS):
            owner_rows[i, : len(self._vis_owner[o])] = self._vis_owner[o]
        self._all_owner_ids = owner_rows[self._all_obj]
        self._plan_id = plan
        self._shown: dict[str, bool | None] = {"lamp": None, "tv": None}
        if plan not in self._cache:
            cells = fp.cells
            index = {(round(x / GRID), round(y / GRID)): k for k, (x, y) in enumerate(cells)}
            self._cache[plan] = PlanCache(OccupancyMap(fp), cells, index, fp.visible)
        self.occ = self._cache[plan].occ
        self._visible_cache: set[str] | None = None

    # ----------------------------------------------------------------- state
    @property
    def position(self) -> np.ndarray:
        """The agent's position ``(2,)`` m (floor plan frame)."""
        return self._pos.copy()

    @property
    def heading(self) -> int:
        """The agent's heading, in multiples of 45 deg from +x (counter-clockwise), 0..7."""
        return self._heading

    @property
    def lamp_on(self) -> bool:
        """Whether the floor lamp is on."""
        return self._on["lamp"]

    @property
    def tv_on(self) -> bool:
        """Whether the TV is on."""
        return self._on["tv"]

    # ----------------------------------------------------------------- visibility
    def visible_objects(
        self, pos: np.ndarray | None = None, heading: int | None = None
    ) -> set[str]:
        """Task objects in view from the agent's pose (or the given one)."""
        pos = self._pos if pos is None else pos
        heading = self._heading if heading is None else heading
        eye = np.array([[pos[0], pos[1], CAMERA_HEIGHT]])
        # One frustum test and one ray batch for all task objects.
        cand = in_frustum(eye, np.array([heading]), self._all_points)[0]
        if not cand.any():
            return set()
        idx = np.flatnonzero(cand)
        hits = self.client.rayTestBatch(
            [eye[0].tolist()] * len(idx), self._all_points[idx].tolist()
        )
        hit_ids = np.array([h[0] for h in hits])
        ok = (self._all_owner_ids[idx] == hit_ids[:, None]).any(1) | (hit_ids < 0)
        return {TASK_OBJECTS[i] for i in np.unique(self._all_obj[idx[ok]])}

    # ----------------------------------------------------------------- reset
    def _current_camera(self) -> Camera:
        return camera_for(self._pos, self._heading)

    def _reset_scene(self, rng: np.random.Generator) -> None:
        plan = int(self.floor_plans[int(rng.integers(len(self.floor_plans)))])
        self._load_plan(plan)
        goal = self._goal
        self._on = {"lamp": bool(rng.random() < 0.5), "tv": bool(rng.random() < 0.5)}
        if goal in (LAMP_ON, LAMP_OFF):
            self._on["lamp"] = goal == LAMP_OFF
        elif goal in (TV_ON, TV_OFF):
            self._on["tv"] = goal == TV_OFF
        cache = self._cache[plan]
        start_ok = np.ones((len(cache.cells), N_HEADINGS), bool)
        if goal == FIND_PILLOW:
            start_ok &= ~cache.visible["pillow"]
        k, h = self._draw_pose(rng, start_ok)
        self._pos = cache.cells[k].copy()
        self._heading = h
        self._visits = {}
        self._record_visit()
        self._visible_cache = None
        self._sync_colors()

    def _draw_pose(self, rng: np.random.Generator, ok: np.ndarray) -> tuple[int, int]:
        cand = np.argwhere(ok)
        if len(cand) == 0:
            raise RuntimeError(f"floor plan {self._plan_id}: no start pose with this condition")
        k, h = cand[int(rng.integers(len(cand)))]
        return int(k), int(h)

    def _sync_colors(self) -> None:
        c = self.client
        if self._shown["lamp"] != self._on["lamp"]:
            rgba = SHADE_ON_RGBA if self._on["lamp"] else self._shade_off_rgba
            for b in self._role_bodies["shade"]:
                c.changeVisualShape(b, -1, rgbaColor=list(rgba))
            self._shown["lamp"] = self._on["lamp"]
        if self._shown["tv"] != self._on["tv"]:
            rgba = SCREEN_ON_RGBA if self._on["tv"] else SCREEN_OFF_RGBA
            for b in self._role_bodies["screen"]:
                c.changeVisualShape(b, -1, rgbaColor=list(rgba))
            self._shown["tv"] = self._on["tv"]

    # ----------------------------------------------------------------- dynamics
    def _apply_action(self, action: Any) -> None:
        a = int(np.asarray(action).item())
        if not 0 <= a < len(ACTION_NAMES):
            raise ValueError(f"HomeEnv action must be in [0, {len(ACTION_NAMES)}), got {action!r}")
        self._pos, self._heading = self._next_pose(self._pos, self._heading, a)
        self._record_visit()
        if a in (TOGGLE_ON, TOGGLE_OFF):
            self._toggle(a == TOGGLE_ON)
        self._visible_cache = None

    def effect_state(self) -> np.ndarray:
        """The pose and the objects' states: ``(x, y, heading, lamp on, TV on)``."""
        return np.r_[self._pos, self._heading, self._on["lamp"], self._on["tv"]].astype(float)

    @staticmethod
    def _cells(xy: np.ndarray) -> np.ndarray:
        """The grid cells ``(..., 2)`` int of floor points ``(..., 2)`` m (cells are ``GRID`` m)."""
        return np.rint(np.asarray(xy, dtype=np.float64) / GRID).astype(np.int64)

    def _record_visit(self) -> None:
        """Mark the robot's cell as visited facing its current heading (one bit per heading)."""
        i, j = self._cells(self._pos)
        cell = (int(i), int(j))
        self._visits[cell] = self._visits.get(cell, 0) | (1 << self._heading)

    def _next_pose(self, pos: np.ndarray, h: int, a: int) -> tuple[np.ndarray, int]:
        if a in MOVE_OFFSETS:
            target = move_target(pos, h, a)
            if can_move(self.occ, pos, target):
                return target, h
            return pos, h
        if a == ROTATE_LEFT:
            return pos, (h + 1) % N_HEADINGS
        if a == ROTATE_RIGHT:
            return pos, (h - 1) % N_HEADINGS
        return pos, h

    def _toggle(self, on: bool) -> None:
        """Toggle the nearest task object in view that can be toggled and is not already so."""
        seen = [o for o in ("lamp", "tv") if o in self._visible() and self._on[o] != on]
        if not seen:
            return

        def dist(o: str) -> float:
            pts = self._vis_points[o]
            return float(np.min(np.linalg.norm(pts[:, :2] - self._pos, axis=1)))

        self._on[min(seen, key=dist)] = on
        self._sync_colors()

    def _visible(self) -> set[str]:
        """Task objects in view from the current pose (cached until the agent moves)."""
        if self._visible_cache is None:
            self._visible_cache = self.visible_objects()
        return self._visible_cache

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        obs, reward, _, truncated, info = super().step(action)
        terminated = self.end_at_success and bool(info["is_success"])
        return obs, reward, terminated, truncated, info

    # ----------------------------------------------------------------- task
    def _view_intent(self) -> int:
        seen = self._visible()
        if len(seen) != 1:
            return self.empty_intent
        obj = next(iter(seen))
        if obj == "lamp":
            return LAMP_ON if self._on["lamp"] else LAMP_OFF
        if obj == "tv":
            return TV_ON if self._on["tv"] else TV_OFF
        return FIND_PILLOW

    def local_occupancy(
        self, pos: np.ndarray | None = None, heading: int | None = None
    ) -> np.ndarray:
        """The noise-free local occupancy grid ``(9, 9)``: +1 occupied, -1 free.

        Cell ``(r, c)`` lies ``(4 - r)`` cells ahead of the agent and ``(4 - c)`` cells to its
        left (row 0 = farthest ahead, column 0 = farthest left); cells are 0.25 m.
        """
        return np.where(self.occ.occupied(self._local_points(pos, heading)), 1.0, -1.0)

    def _local_points(
        self, pos: np.ndarray | None = None, heading: int | None = None
    ) -> np.ndarray:
        """Floor points ``(9, 9, 2)`` m of the local grid's cells (see :meth:`local_occupancy`)."""
        pos = self._pos if pos is None else np.asarray(pos, dtype=np.float64)
        heading = self._heading if heading is None else heading
        half = LOCAL_GRID // 2
        ahead = (half - np.arange(LOCAL_GRID)) * GRID
        fwd = heading_vector(heading)
        left = np.array([-fwd[1], fwd[0]])
        return pos + ahead[:, None, None] * fwd + ahead[None, :, None] * left

    def local_visits(self) -> np.ndarray:
        """Where the robot has looked this episode, in :meth:`local_occupancy`'s grid ``(9, 9)``:
        ``2 f - 1`` with ``f`` the share of the 8 headings it has faced while standing in that
        cell (-1 = never there, +1 = turned full circle there)."""
        cells = self._cells(self._local_points()).reshape(-1, 2)
        faced = np.array(
            [bin(self._visits.get((int(i), int(j)), 0)).count("1") for i, j in cells], np.float64
        )
        return (2.0 * faced / N_HEADINGS - 1.0).reshape(LOCAL_GRID, LOCAL_GRID)

    def _robot_state(self) -> np.ndarray:
        """The noisy local occupancy grid, flattened ``(81,)`` in [-1, 1]: each cell flips with
        probability 0.05 and gets Gaussian noise (std 0.1); with ``visit_memory``, then
        :meth:`local_visits` flattened (exact: odometry over one episode), ``(162,)``."""
        grid = self.local_occupancy()
        rng = self.np_random
        flip = rng.random(grid.shape) < OCC_FLIP_P
        grid = np.where(flip, -grid, grid) + rng.normal(0.0, OCC_NOISE_STD, grid.shape)
        state = np.clip(grid, -1.0, 1.0).reshape(-1)
        if self.visit_memory:
            state = np.r_[state, self.local_visits().reshape(-1)]
        return state

    def _goal_done(self) -> bool:
        g = self._goal
        if g == LAMP_ON:
            return self._on["lamp"]
        if g == LAMP_OFF:
            return not self._on["lamp"]
        if g == TV_ON:
            return self._on["tv"]
        if g == TV_OFF:
            return not self._on["tv"]
        return "pillow" in self._visible()

    def _is_success(self) -> bool:
        return self._goal_done()

    def _target_object(self) -> str:
        return {LAMP_ON: "lamp", LAMP_OFF: "lamp", TV_ON: "tv", TV_OFF: "tv"}.get(
            self._goal, "pillow"
        )

    def _task_reward(self) -> float:
        """Hand-tuned reward (E2E / Oracle only): 1 on success, ``REWARD_TARGET_IN_VIEW`` (0.1)
        while the target object is in view (toggle it now), else ``REWARD_STEP`` (-0.01)."""
        if self._is_success():
            return 1.0
        return REWARD_TARGET_IN_VIEW if self._target_object() in self._visible() else REWARD_STEP

    def oracle_action(self) -> int:
        """The scripted solver (privileged state): BFS on the pose lattice to a pose where the
        target object is in view, then toggle it."""
        obj = self._target_object()
        if obj in self._visible():
            if obj == "pillow":
                return TOGGLE_OFF  # already successful: a toggle keeps the pose (and the view)
            return TOGGLE_ON if self._goal in (LAMP_ON, TV_ON) else TOGGLE_OFF
        cache = self._cache[self._plan_id]
        dist = distance_field(cache, obj)
        # On the lattice (always, from a reset) the solver stays on it; a pose a policy left
        # off the lattice is approximated by its nearest lattice node.
        exact = math.isfinite(pose_distance(cache, self._pos, self._heading, dist, exact=True))
        best, best_a = math.inf, ROTATE_LEFT
        for a in (MOVE_AHEAD, MOVE_BACK, MOVE_LEFT, MOVE_RIGHT, ROTATE_LEFT, ROTATE_RIGHT):
            pos, h = self._next_pose(self._pos, self._heading, a)
            if a in MOVE_OFFSETS and np.array_equal(pos, self._pos):
                continue
            d = pose_distance(cache, pos, h, dist, exact)
            if d < best:
                best, best_a = d, a
        return best_a

    # ----------------------------------------------------------------- pair collection
    def exploration_step(
        self, rng: np.random.Generator
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Teleport to a pose whose view intent is uniform over the 5 intents + empty.

        A lattice pose that sees exactly the wanted task object (or none) is drawn, moved off
        the lattice by up to half a cell when the view stays the same, and the seen object's
        on/off state is set to show the intent.
        """
        cache = self._cache[self._plan_id]
        label = int(rng.integers(self.n_intents + 1))
        vis = cache.visible
        count = vis["lamp"].astype(int) + vis["tv"] + vis["pillow"]
        if label == self.empty_intent:
            ok = count == 0
        else:
            obj = ("lamp", "lamp", "tv", "tv", "pillow")[label]
            ok = vis[obj] & (count == 1)
        if not ok.any():
            ok = np.ones_like(count, bool)
        k, h = self._draw_pose(rng, ok)
        self._on = {"lamp": bool(rng.random() < 0.5), "tv": bool(rng.random() < 0.5)}
        if label in (LAMP_ON, LAMP_OFF):
            self._on["lamp"] = label == LAMP_ON
        elif label in (TV_ON, TV_OFF):
            self._on["tv"] = label == TV_ON
        self._pos, self._heading = cache.cells[k].copy(), h
        want = {o for o in TASK_OBJECTS if vis[o][k, h]}
        jitter = cache.cells[k] + rng.uniform(-GRID / 2, GRID / 2, 2)
        if cache.occ.is_free(jitter) and self.visible_objects(jitter, h) == want:
            self._pos = jitter
        self._visible_cache = None
        self._sync_colors()
        return self._observe()
