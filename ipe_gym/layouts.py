"""Procedural obstacle layouts: a seeded generator of scenes that need avoidance.

A scene with a ``layout`` mapping (``assets/scenes/procedural.yaml``) does not fix where its
obstacles stand. Its movable obstacles are a *pool*: ramps, ceiling plates, ceiling features and
walls, each given at the origin (a ramp's foot, a plate's or wall's centre at x = y = 0, yaw 0).
At every reset the generator draws a layout from the env's seed:

- a start and a goal across the arena, in either direction, and the vehicle's yaw;
- a *primary* obstacle the straight start-goal line runs into, drawn from ``motifs``:

  - ``ramp``: the line runs low (0.1-0.15 m) into a slope; the goal lies beyond its platform;
  - ``ceiling`` / ``ceiling_feature``: the line climbs through the plate's height under it, to a
    goal above that height beyond it (the paper's Fig. 8(b));
  - ``wall``: a wall slanted across the line (the paper's Fig. 8(c)), the crossing 0.25-0.45 m
    short of the end the line leads to;
  - ``corner``: such a wall, with a second one at its far end at a right angle (an L);

- up to ``levels[difficulty].obstacles`` obstacles in all: the rest stand anywhere in the arena
  (walls among them slanted to the line by the level's ``wall_angle``, as the primary one).

Obstacles of the pool a layout does not use are parked under the floor
(:data:`ipe_gym.obstacles.base.PARKED_OFFSET`). A drawn layout is kept only if :meth:`LayoutGenerator.problem`
finds nothing wrong: start and goal inside the arena and at least ``clearance`` from every
obstacle, obstacles at least ``spacing`` apart, and the vehicle, carried along the straight line
from start to goal, touching an obstacle somewhere (so a blind flight collides). Otherwise the
generator draws again from the same stream.

**Splits.** A layout is a function of its id (an integer the env draws from its seed) and the
split: the generator's stream is ``SeedSequence(id, spawn_key=(split index,))``, so the ``train``
and ``test`` splits draw from disjoint streams and no test layout is a training layout.

The layout's configuration (``scene.layout``: splits, motifs, difficulty levels) and its checks are
:mod:`ipe_gym.layout_config`.

Every obstacle goes through the mocap path (``data.mocap_pos`` / ``mocap_quat``), so each vehicle
of a vector env flies its own layout.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from ipe_gym.layout_config import MOTIF_NEEDS, POOL_TYPES, SPLITS, layout_config
from ipe_gym.obstacles import PARKED_OFFSET, parse_obstacles, rotate
from ipe_gym.obstacles.builtin import Ramp
from ipe_gym.scene import TOUCH_TOLERANCE, BuiltScene, arena_bounds, nearest_geoms, obstacle_geoms, pose_vehicle

MIN_RAMP_RISE = 0.15  # m: a ramp's top stays this high after the layout sinks it into the floor
PATH_STEP = 0.02  # m, spacing of the vehicle poses that test the straight start-goal line
MIN_HEIGHT = 0.1  # m, lowest start or goal (centre of mass above the floor)
LAYOUT_IDS = 2**62  # layout ids are drawn from [0, LAYOUT_IDS)


@dataclass(frozen=True)
class Layout:
    """One drawn layout: where the vehicle starts and must go, and where every pool obstacle is."""

    layout_id: int
    split: str
    start: np.ndarray  # (3,) m
    yaw: float  # rad, the vehicle's
    goals: np.ndarray  # (g, 3) m
    offsets: np.ndarray  # (n_mocap, 3) m, data.mocap_pos of every movable obstacle
    yaws: np.ndarray  # (n_mocap,) rad, their turn about the world z axis
    kinds: tuple[str, ...]  # (n_mocap,) the motif each obstacle plays ("" for parked)
    groups: np.ndarray  # (n_mocap,) int, obstacles placed together (a corner's two walls); -1 parked

    @property
    def active(self) -> np.ndarray:
        """The obstacles this layout uses, (n_mocap,) bool."""
        return self.groups >= 0

    @property
    def primary(self) -> str:
        """The motif the straight start-goal line was drawn to cross (group 0's), e.g. "ramp"."""
        return self.kinds[int(np.flatnonzero(self.groups == 0)[0])]


@dataclass(frozen=True)
class Slot:
    mocap: int  # index into data.mocap_pos
    type: str
    config: Any  # the obstacle's validated Config

    @property
    def slope(self) -> float:
        return float(self.config.rise / self.config.length) if self.type == "ramp" else 0.0


def _check_pool_entry(index: int, kind: str, config: Any) -> None:
    key = f"scene.obstacles[{index}]"
    anchor = config.start if kind == "ramp" else config.center
    if np.any(np.abs(np.asarray(anchor, dtype=float)) > 1e-12) or float(getattr(config, "yaw", 0.0)) != 0.0:
        where = "start" if kind == "ramp" else "center"
        raise ValueError(
            f"config key '{key}': a procedural layout places its obstacles itself, so each must be "
            f"given at the origin ({where} [0, 0], yaw 0)"
        )
    if any(config.jitter):
        raise ValueError(f"config key '{key}.jitter': a procedural layout draws the placement; give no jitter")


class LayoutGenerator:
    """Draws :class:`Layout` s for one compiled scene (see the module docstring)."""

    def __init__(self, config: Mapping[str, Any], scene: BuiltScene):
        scene_cfg = config["scene"]
        self.config = c = layout_config(config)
        self.level = c.levels[c.difficulty]
        goals = np.asarray(scene_cfg.get("goals") or [], dtype=float)
        if goals.shape != (1, 3):
            raise ValueError(
                "a scene with 'scene.layout' needs exactly one entry in 'scene.goals' (the layout "
                "replaces it at every reset)"
            )
        self.scene = scene
        self.arena_low, self.arena_high = arena_bounds(scene_cfg)
        self.slots: dict[str, list[Slot]] = {t: [] for t in POOL_TYPES}
        mocap = 0
        for index, (cls, params) in enumerate(parse_obstacles(scene_cfg["obstacles"])):
            if not cls.movable:
                continue
            if cls.name not in POOL_TYPES:
                raise ValueError(
                    f"config key 'scene.obstacles[{index}].type': a procedural layout's pool holds "
                    f"{', '.join(POOL_TYPES)}, got {cls.name!r}"
                )
            _check_pool_entry(index, cls.name, params)
            if (
                cls.name == "ramp"
                and "ramp" in c.motifs
                and isinstance(params, Ramp.Config)
                and params.rise < MIN_RAMP_RISE
            ):
                raise ValueError(
                    f"config key 'scene.obstacles[{index}].rise': a procedural ramp must rise at least "
                    f"{MIN_RAMP_RISE} m (the layout sinks it by up to 0.1 m), got {params.rise:g}"
                )
            self.slots[cls.name].append(Slot(mocap, cls.name, params))
            mocap += 1
        self.n_mocap = mocap
        for motif in c.motifs:
            kind, count = MOTIF_NEEDS[motif]
            if len(self.slots[kind]) < count:
                raise ValueError(
                    f"config key 'scene.layout.motifs' holds '{motif}', which needs {count} "
                    f"{kind} obstacle(s) in 'scene.obstacles', found {len(self.slots[kind])}"
                )
        if "ramp" in c.motifs and not any(slot.slope <= self.level.max_slope for slot in self.slots["ramp"]):
            raise ValueError(
                f"config key 'scene.layout.levels[{c.difficulty}].max_slope' ({self.level.max_slope:g}) "
                "is below the slope of every ramp of the pool, so the 'ramp' motif cannot be drawn"
            )
        # the extra obstacles: any motif but the corner (a primary's), as the obstacle type it places
        self._extra_kinds = [m for m in c.motifs if m != "corner"] or ["wall"]
        model = scene.model
        self._data = mujoco.MjData(model)  # scratch: the validity tests never touch a vehicle's data
        self._vehicle_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == scene.body_id]
        self._geoms_of: dict[int, list[int]] = {m: [] for m in range(self.n_mocap)}
        for g in obstacle_geoms(model):
            mocap_id = int(model.body_mocapid[model.geom_bodyid[g]])
            if mocap_id >= 0:
                self._geoms_of[mocap_id].append(g)

    # ---- drawing ---------------------------------------------------------------------------------
    def stream(self, layout_id: int) -> np.random.Generator:
        """The generator of layout ``layout_id`` in this split (disjoint from the other split's)."""
        return np.random.default_rng(
            np.random.SeedSequence(int(layout_id), spawn_key=(SPLITS.index(self.config.split),))
        )

    def draw(self, layout_id: int) -> Layout:
        """The layout ``layout_id`` of this split: the first valid draw of its stream."""
        rng = self.stream(layout_id)
        for _ in range(self.config.attempts):
            layout = self._propose(rng, int(layout_id))
            if layout is not None and self.problem(layout) is None:
                return layout
        raise ValueError(
            f"no valid layout in {self.config.attempts} draws (config key 'scene.layout.attempts') for "
            f"layout id {layout_id} at difficulty {self.config.difficulty}: the arena, the pool or the "
            "level's clearance leave too little room"
        )

    def _propose(self, rng: np.random.Generator, layout_id: int) -> Layout | None:
        c, level = self.config, self.level
        low, high = self.arena_low, self.arena_high
        ends = np.array(
            [
                [low[0] + c.margin, rng.uniform(-c.lateral, c.lateral)],
                [high[0] - c.margin, rng.uniform(-c.lateral, c.lateral)],
            ]
        )
        if rng.random() < 0.5:  # fly either way along x
            ends = ends[::-1]
        start_xy, goal_xy = ends
        offsets = np.tile(np.asarray(PARKED_OFFSET, dtype=float), (self.n_mocap, 1))
        yaws = np.zeros(self.n_mocap)
        kinds = [""] * self.n_mocap
        groups = -np.ones(self.n_mocap, dtype=np.int64)
        free = {t: list(range(len(s))) for t, s in self.slots.items()}

        def take(kind: str) -> Slot | None:
            choices = free[kind]
            if kind == "ramp":
                choices = [k for k in choices if self.slots["ramp"][k].slope <= level.max_slope]
            if not choices:
                return None
            k = int(rng.choice(choices))
            free[kind].remove(k)
            return self.slots[kind][k]

        def put(slot: Slot, offset: ArrayLike, yaw: float, motif: str, group: int) -> None:
            offsets[slot.mocap], yaws[slot.mocap] = offset, yaw
            kinds[slot.mocap], groups[slot.mocap] = motif, group

        motif = str(rng.choice(c.motifs))
        heights = self._place_primary(rng, motif, start_xy, goal_xy, take, put)
        if heights is None:
            return None
        count = int(rng.integers(level.obstacles[0], level.obstacles[1] + 1))
        for group in range(1, count):
            kind = str(rng.choice(self._extra_kinds))
            slot = take(kind)
            if slot is None:
                continue
            xy = rng.uniform(low[:2] + 0.3, high[:2] - 0.3)
            if kind == "ramp":
                sink = rng.uniform(0.0, max(0.0, float(slot.config.rise) - 0.1))
                put(slot, (*xy, -sink), float(rng.uniform(-np.pi, np.pi)), kind, group)
            elif kind in ("ceiling", "ceiling_feature"):
                put(
                    slot, (*xy, rng.uniform(0.5, min(1.2, high[2] - 0.2)) - float(slot.config.height)), 0.0, kind, group
                )
            else:
                # slanted to the line like the primary wall: one across it at a right angle would be a
                # trap for any field-like policy (attraction and repulsion cancel), not a test of sensing
                along = self._slanted((goal_xy - start_xy) / np.linalg.norm(goal_xy - start_xy), rng)
                put(slot, (*xy, 0.0), float(np.arctan2(-along[0], along[1])), kind, group)
        start = np.array([*start_xy, heights[0]])
        goal = np.array([*goal_xy, heights[1]])
        return Layout(
            layout_id,
            c.split,
            start,
            float(rng.uniform(-np.pi, np.pi)),
            goal[None],
            offsets,
            yaws,
            tuple(kinds),
            groups,
        )

    def _slanted(self, direction: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``direction`` (2,) turned either way by an angle drawn from the level's ``wall_angle``."""
        return rotate(direction, np.radians(rng.uniform(*self.level.wall_angle)) * rng.choice([-1.0, 1.0]))

    def _place_primary(
        self,
        rng: np.random.Generator,
        motif: str,
        start_xy: np.ndarray,
        goal_xy: np.ndarray,
        take: Callable[[str], Slot | None],
        put: Callable[[Slot, ArrayLike, float, str, int], None],
    ) -> tuple[float, float] | None:
        """Place the obstacle the straight line runs into; the start's and goal's heights (m)."""
        line = goal_xy - start_xy
        length = float(np.linalg.norm(line))
        direction = line / length
        heading = float(np.arctan2(direction[1], direction[0]))
        if motif == "ramp":
            slot = take("ramp")
            if slot is None:
                return None
            foot = start_xy + rng.uniform(0.45, 0.8) * direction
            sink = rng.uniform(0.0, min(0.1, float(slot.config.rise) - MIN_RAMP_RISE))
            put(slot, (*foot, -sink), heading + rng.uniform(-0.3, 0.3), motif, 0)
            return rng.uniform(MIN_HEIGHT, 0.15), rng.uniform(MIN_HEIGHT, 0.25)
        if motif in ("ceiling", "ceiling_feature"):
            slot = take(motif)
            if slot is None:
                return None
            plate = slot.config
            height = rng.uniform(0.55, 1.0) if motif == "ceiling" else rng.uniform(0.5, 0.9)
            z_start, z_goal = height - rng.uniform(0.22, 0.35), height + rng.uniform(0.1, 0.25)
            crossing = start_xy + (height - z_start) / (z_goal - z_start) * line
            # the plate's reach along the line from its centre, and the crossing's depth under it
            reach = float(plate.size[0] * abs(direction[0]) + plate.size[1] * abs(direction[1]))
            depth = rng.uniform(0.05, max(0.06, min(0.2, reach - 0.03)))
            normal = np.array([-direction[1], direction[0]])
            centre = crossing + (depth - reach) * direction + rng.uniform(-0.3, 0.3) * min(plate.size) * normal
            put(slot, (*centre, height - float(plate.height)), 0.0, motif, 0)
            return z_start, z_goal
        # wall and corner: a wall slanted across the line; the line leads along it to its near end
        slot = take("wall")
        if slot is None:
            return None
        along = self._slanted(direction, rng)  # the wall's direction, toward the end the vehicle slides to
        crossing = start_xy + rng.uniform(0.4, 0.6) * line
        half = float(slot.config.size[1])
        centre = crossing + (rng.uniform(0.25, 0.45) - half) * along
        put(slot, (*centre, 0.0), float(np.arctan2(-along[0], along[1])), motif, 0)
        if motif == "corner":
            second = take("wall")
            if second is None:
                return None
            back = centre - half * along
            normal = np.array([-along[1], along[0]])
            if normal @ (goal_xy - crossing) < 0:
                normal = -normal
            put(
                second,
                (*(back + float(second.config.size[1]) * normal), 0.0),
                float(np.arctan2(-normal[0], normal[1])),
                motif,
                0,
            )
        z = rng.uniform(0.35, 1.0)
        return z, float(np.clip(z + rng.uniform(-0.1, 0.1), 0.3, 1.05))

    # ---- validity -------------------------------------------------------------------------------
    def _pose(self, layout: Layout, position: np.ndarray) -> None:
        pose_vehicle(self.scene.model, self._data, position, layout.yaw, layout.offsets, layout.yaws)

    def _nearest(self, geoms: list[int], reach: float) -> float:
        """Smallest signed distance (m) of the vehicle's geoms to ``geoms``, capped at ``reach``."""
        return nearest_geoms(self.scene.model, self._data, self._vehicle_geoms, geoms, reach)[0]

    def problem(self, layout: Layout) -> str | None:
        """What makes ``layout`` invalid (a sentence), None for a valid one (module docstring)."""
        low, high, level = self.arena_low, self.arena_high, self.level
        active = [m for m in range(self.n_mocap) if layout.groups[m] >= 0]
        geoms = [g for m in active for g in self._geoms_of[m]]
        model = self.scene.model
        placed = len(set(layout.groups[active].tolist()))
        if placed < level.obstacles[0]:  # an extra obstacle found no free slot of its type
            return f"{placed} obstacle(s) placed, fewer than the level's least, {level.obstacles[0]}"
        for name, point in (("start", layout.start), *((f"goal {k + 1}", g) for k, g in enumerate(layout.goals))):
            if np.any(point < low) or np.any(point > high) or point[2] < MIN_HEIGHT:
                return f"the {name} {np.round(point, 3).tolist()} is outside the arena or below {MIN_HEIGHT} m"
            self._pose(layout, point)
            if self._nearest(geoms, level.clearance) < level.clearance:
                return f"the {name} is nearer than {level.clearance} m to an obstacle"
        self._pose(layout, layout.start)
        for i, a in enumerate(active):
            for b in active[i + 1 :]:
                if layout.groups[a] == layout.groups[b]:
                    continue
                gap = min(
                    mujoco.mj_geomDistance(model, self._data, ga, gb, self.config.spacing, None)
                    for ga in self._geoms_of[a]
                    for gb in self._geoms_of[b]
                )
                if gap < self.config.spacing:
                    return f"obstacles {a} and {b} of the pool are nearer than {self.config.spacing} m"
        points = np.vstack([layout.start, layout.goals])
        for p, q in zip(points[:-1], points[1:], strict=True):
            samples = max(2, int(np.ceil(np.linalg.norm(q - p) / PATH_STEP)) + 1)
            for t in np.linspace(0.0, 1.0, samples):
                self._pose(layout, p + t * (q - p))
                if self._nearest(geoms, 0.01) <= TOUCH_TOLERANCE:
                    return None
        return "the straight line from start to goal meets no obstacle"


def make_layout_generator(config: Mapping[str, Any], scene: BuiltScene) -> LayoutGenerator | None:
    """The scene's layout generator, None for a scene without ``scene.layout``."""
    return None if config["scene"].get("layout") is None else LayoutGenerator(config, scene)
