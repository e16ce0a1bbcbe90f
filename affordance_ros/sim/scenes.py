"""
Procedural, seeded scenes (kitchen, stepping) and their construction in PyBullet.

A scene is first described as plain data (:class:`SceneSpec`: objects made
of parts made of box / cylinder / sphere shapes, parts connected by
prismatic or revolute joints), generated from ``config/scene_<name>.yaml``
and a seed; :class:`BuiltScene` then creates it in a PyBullet client and
answers ground-truth questions about its current state.

Frames: world z up; the robot starts at the scene's ``robot_start`` (x, y,
yaw). Every furniture object has its own frame: origin on the floor at the
middle of its front, +x pointing OUT of the front (towards the room), z up.
Doors open outwards (joint angle >= 0), drawers slide out along +x of their
object (joint position >= 0 m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from affordance_ros.core.primitives import Cylinder, Sphere
from affordance_ros.paths import load_named_config

from .ground_truth import PrimitiveTruth, plane_from_face
from ..robot.kinematics import make_pose, matrix_to_quat, quat_to_matrix, rpy_matrix
from ..robot.reach import Footprint

SCENES = ("kitchen", "stepping")

WOOD = (0.76, 0.6, 0.42, 1.0)
WHITE = (0.92, 0.92, 0.9, 1.0)
STEEL = (0.6, 0.62, 0.66, 1.0)
GREY = (0.55, 0.55, 0.55, 1.0)
FLOOR = (0.45, 0.42, 0.4, 1.0)
BOARD = (0.72, 0.55, 0.35, 1.0)

FACE_AXES = {"+x": (0, 1), "-x": (0, -1), "+y": (1, 1), "-y": (1, -1), "+z": (2, 1), "-z": (2, -1)}


# ---------------------------------------------------------------- description


@dataclass
class Shape:
    """
    A primitive solid in its part's frame.

    ``size``: box = full side lengths (sx, sy, sz); cylinder = (radius,
    length) along the shape's local z; sphere = (radius,).
    ``export``: contributes ground-truth primitives (box: its faces that are
    not hidden inside other solids at build time, restricted to ``faces`` if
    given; cylinder: a Cylinder; sphere: a Sphere).
    """

    kind: str
    size: tuple
    xyz: tuple = (0.0, 0.0, 0.0)
    rpy: tuple = (0.0, 0.0, 0.0)
    role: str = "panel"
    export: bool = True
    faces: tuple | None = None
    color: tuple = WHITE


@dataclass
class JointSpec:
    """
    Joint from the parent part to a child part.

    ``xyz``/``rpy`` = child frame in the parent frame.
    """

    type: str  # "prismatic" | "revolute"
    axis: tuple
    xyz: tuple
    rpy: tuple = (0.0, 0.0, 0.0)
    lower: float = 0.0
    upper: float = 0.0
    friction: float = 0.0  # N or N m: max force of a zero-velocity motor (dry friction)


@dataclass
class Part:
    name: str
    shapes: list[Shape]
    mass: float = 0.0
    parent: str | None = None  # None = the object's base part
    joint: JointSpec | None = None


@dataclass
class SceneObject:
    """One PyBullet multibody: a base part (static if ``base.mass == 0``) and jointed links."""

    name: str
    category: str
    xyz: tuple
    yaw: float
    base: Part
    links: list[Part] = field(default_factory=list)
    lateral_friction: float = 0.8
    meta: dict = field(default_factory=dict)

    @property
    def loose(self) -> bool:
        return self.base.mass > 0

    def pose(self) -> np.ndarray:
        return make_pose(self.xyz, rpy_matrix(0.0, 0.0, self.yaw))


@dataclass
class SceneSpec:
    name: str
    seed: int
    objects: list[SceneObject]
    robot_start: dict  # robot name -> (x, y, yaw)
    params: dict = field(default_factory=dict)

    def object(self, name: str) -> SceneObject:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(name)


# ---------------------------------------------------------------- shape helpers


def box(
    size, xyz, role="panel", color=WHITE, export=True, faces=None, rpy=(0.0, 0.0, 0.0)
) -> Shape:
    return Shape(
        "box",
        tuple(float(s) for s in size),
        tuple(float(v) for v in xyz),
        tuple(rpy),
        role,
        export,
        faces,
        color,
    )


def bar_handle(
    center,
    axis: str,
    length: float,
    radius: float,
    standoff: float,
    stem_radius: float,
    color=STEEL,
) -> list[Shape]:
    """
    Build a bar handle in front of a panel.

    The panel's front surface is the plane x = center[0] - standoff.
    ``axis`` is "y" (horizontal bar) or "z" (vertical bar); two stems
    connect the bar to the panel.
    """
    cx, cy, cz = center
    rpy = (math.pi / 2, 0.0, 0.0) if axis == "y" else (0.0, 0.0, 0.0)
    shapes = [Shape("cylinder", (radius, length), (cx, cy, cz), rpy, "handle", True, None, color)]
    inset = 0.5 * length - max(0.015, 0.12 * length)
    for s in (-1.0, 1.0):
        off = (0.0, s * inset, 0.0) if axis == "y" else (0.0, 0.0, s * inset)
        stem_len = standoff
        shapes.append(
            Shape(
                "cylinder",
                (stem_radius, stem_len),
                (cx - standoff / 2, cy + off[1], cz + off[2]),
                (0.0, math.pi / 2, 0.0),
                "standoff",
                False,
                None,
                color,
            )
        )
    return shapes


def knob(center, radius: float, standoff: float, stem_radius: float, color=STEEL) -> list[Shape]:
    cx, cy, cz = center
    return [
        Shape("sphere", (radius,), (cx, cy, cz), (0, 0, 0), "knob", True, None, color),
        Shape(
            "cylinder",
            (stem_radius, standoff),
            (cx - standoff / 2, cy, cz),
            (0.0, math.pi / 2, 0.0),
            "standoff",
            False,
            None,
            color,
        ),
    ]


def _rng_choice(rng, options, weights=None):
    options = list(options)
    if weights is not None:
        w = np.asarray(weights, float)
        return options[int(rng.choice(len(options), p=w / w.sum()))]
    return options[int(rng.integers(len(options)))]


def _uniform(rng, lo_hi):
    if isinstance(lo_hi, (int, float)):
        return float(lo_hi)
    lo, hi = lo_hi
    return float(rng.uniform(lo, hi))


# ---------------------------------------------------------------- kitchen


class _Kitchen:
    """Builds the kitchen SceneSpec; one method per furniture type."""

    def __init__(self, params: dict, seed: int):
        self.p = params
        self.rng = np.random.default_rng(seed)
        self.seed = seed
        self.objects: list[SceneObject] = []
        h = params["handles"]
        self.h = h

    # -- handles

    def _handle(self, center, axis, allow_knob=True, force_bar=False, length_max=None):
        h = self.h
        if allow_knob and not force_bar and self.rng.random() < h["knob_probability"]:
            r = _uniform(self.rng, h["knob_radius"])
            c = (center[0] + h["knob_standoff"], center[1], center[2])
            return knob(c, r, h["knob_standoff"], h["stem_radius"])
        r = _uniform(self.rng, h["bar_radius"])
        L = _uniform(self.rng, h["bar_length"])
        if length_max is not None:
            L = min(L, length_max)
        c = (center[0] + h["standoff"], center[1], center[2])
        return bar_handle(c, axis, L, r, h["standoff"], h["stem_radius"])

    # -- parts

    def _drawer(self, name, width, z0, height, depth, phys, handle_height=None):
        """Drawer part in its carcass frame: front panel in x in [-t, 0], slides along +x."""
        t = phys["front_thickness"]
        g = phys["gap"]
        tray_depth = depth - t - 0.05
        zc = z0 + height / 2
        shapes = [
            box((t, width - 2 * g, height - 2 * g), (-t / 2, 0, 0), "front", WHITE),
            box(
                (tray_depth, width - 2 * g - 0.04, height - 2 * g - 0.03),
                (-t - tray_depth / 2, 0, -0.01),
                "drawer_body",
                WHITE,
            ),
        ]
        hz = 0.0 if handle_height is None else handle_height - zc
        shapes += self._handle((0.0, 0.0, hz), "y", length_max=width - 0.08)
        travel = phys["drawer_travel"] * depth
        j = JointSpec(
            "prismatic",
            (1, 0, 0),
            (0.0, 0.0, zc),
            lower=0.0,
            upper=travel,
            friction=phys["drawer_friction"],
        )
        return Part(name, shapes, phys["drawer_mass"], None, j)

    def _door(
        self,
        name,
        width,
        z0,
        height,
        phys,
        hinge_side: str,
        handle_z=None,
        handle_axis="z",
        force_bar=False,
    ):
        """Door hinged at one vertical edge, opening outwards; handle near the free edge."""
        t = phys["front_thickness"]
        g = phys["gap"]
        s = 1.0 if hinge_side == "left" else -1.0  # hinge at +y (left) or -y (right) of the front
        w = width - 2 * g
        shapes = [box((t, w, height - 2 * g), (-t / 2, -s * w / 2, height / 2), "front", WHITE)]
        free_y = -s * (w - phys["handle_edge_offset"])
        hz = height / 2 if handle_z is None else handle_z - z0
        if handle_axis == "y":
            free_y = -s * w / 2
        shapes += self._handle(
            (0.0, free_y, hz), handle_axis, force_bar=force_bar, length_max=min(height - 0.1, 0.45)
        )
        axis = (0, 0, 1) if s > 0 else (0, 0, -1)
        j = JointSpec(
            "revolute",
            axis,
            (0.0, s * (width / 2 - g), z0),
            lower=0.0,
            upper=phys["door_open"],
            friction=phys["door_friction"],
        )
        return Part(name, shapes, phys["door_mass"], None, j)

    def _carcass(self, width, depth, height, plinth, color=WHITE, z0=0.0, top=None):
        t = self.p["physics"]["front_thickness"]
        shapes = []
        if plinth > 0:
            shapes.append(
                box(
                    (depth - 0.06 - t, width, plinth),
                    (-(t + 0.06) - (depth - 0.06 - t) / 2, 0, plinth / 2),
                    "plinth",
                    GREY,
                )
            )
        shapes.append(
            box(
                (depth - t, width, height - plinth),
                (-t - (depth - t) / 2, 0, z0 + plinth + (height - plinth) / 2),
                "carcass",
                color,
            )
        )
        return shapes

    # -- furniture

    def base_unit(self, name, y, width, depth, kind):
        c = self.p["counter"]
        phys = self.p["physics"]
        H = c["height"]
        plinth = c["plinth"]
        shapes = self._carcass(width, depth, H, plinth)
        links = []
        body_h = H - plinth
        if kind == "drawers":
            n = int(self.rng.integers(c["drawer_count"][0], c["drawer_count"][1] + 1))
            # the lowest drawer is shallow in height so that its handle sits near the floor
            fr = np.array([1.0] * n)
            fr = fr / fr.sum()
            z = plinth
            for i in range(n):
                hgt = body_h * fr[i]
                links.append(
                    self._drawer(
                        f"drawer_{i}",
                        width,
                        z,
                        hgt,
                        depth,
                        phys,
                        handle_height=z + hgt - c["drawer_handle_from_top"] if hgt > 0.2 else None,
                    )
                )
                z += hgt
            links.reverse()
        elif kind == "door":
            hinge = _rng_choice(self.rng, ("left", "right"))
            links.append(
                self._door(
                    "door",
                    width,
                    plinth,
                    body_h,
                    phys,
                    hinge,
                    handle_z=H - c["door_handle_from_top"],
                )
            )
        else:  # "drawer_door": a top drawer above a door
            dh = c["top_drawer_height"]
            links.append(self._drawer("drawer_0", width, H - dh, dh, depth, phys))
            hinge = _rng_choice(self.rng, ("left", "right"))
            links.append(
                self._door(
                    "door",
                    width,
                    plinth,
                    body_h - dh,
                    phys,
                    hinge,
                    handle_z=H - dh - c["door_handle_from_top"],
                )
            )
        # countertop slab over the unit (its front overhangs)
        top_t = c["top_thickness"]
        ov = c["top_overhang"]
        shapes.append(
            box(
                (depth + ov, width, top_t),
                (ov - (depth + ov) / 2, 0, H + top_t / 2),
                "countertop",
                WOOD,
            )
        )
        x = self.p["room"]["wall_x"] - depth
        self.objects.append(
            SceneObject(
                name,
                "base_unit",
                (x, y, 0.0),
                math.pi,
                Part("carcass", shapes),
                links,
                meta={"kind": kind, "width": width, "depth": depth},
            )
        )

    def wall_unit(self, name, y, width):
        w = self.p["wall_cabinets"]
        phys = self.p["physics"]
        depth, z0, H = w["depth"], w["bottom"], w["height"]
        t = phys["front_thickness"]
        shapes = [
            box((depth - t, width, H), (-t - (depth - t) / 2, 0, z0 + H / 2), "carcass", WHITE)
        ]
        place = _rng_choice(
            self.rng,
            ("bottom", "top"),
            (1.0 - w["top_handle_probability"], w["top_handle_probability"]),
        )
        hinge = _rng_choice(self.rng, ("left", "right"))
        hz = z0 + w["handle_inset"] if place == "bottom" else z0 + H - w["handle_inset"]
        links = [self._door("door", width, z0, H, phys, hinge, handle_z=hz, handle_axis="y")]
        x = self.p["room"]["wall_x"] - depth
        self.objects.append(
            SceneObject(
                name,
                "wall_unit",
                (x, y, 0.0),
                math.pi,
                Part("carcass", shapes),
                links,
                meta={"handle": place},
            )
        )

    def tall_unit(self, name, y):
        tu = self.p["tall_unit"]
        phys = self.p["physics"]
        width, depth, H, split = tu["width"], tu["depth"], tu["height"], tu["split"]
        plinth = self.p["counter"]["plinth"]
        shapes = self._carcass(width, depth, H, plinth)
        hinge = _rng_choice(self.rng, ("left", "right"))
        # tall-unit handles are always bars: they are the reachability extremes (near the floor,
        # very high)
        links = [
            self._door(
                "door_low",
                width,
                plinth,
                split - plinth,
                phys,
                hinge,
                handle_z=tu["low_handle"],
                handle_axis="y",
                force_bar=True,
            ),
            self._door(
                "door_high",
                width,
                split,
                H - split,
                phys,
                hinge,
                handle_z=tu["high_handle"],
                handle_axis="y",
                force_bar=True,
            ),
        ]
        x = self.p["room"]["wall_x"] - depth
        self.objects.append(
            SceneObject(name, "tall_unit", (x, y, 0.0), math.pi, Part("carcass", shapes), links)
        )

    def fridge(self, name, y):
        f = self.p["fridge"]
        phys = dict(self.p["physics"])
        phys["door_mass"] = f["door_mass"]
        width, depth, H, split = f["width"], f["depth"], f["height"], f["split"]
        shapes = self._carcass(width, depth, H, 0.0, color=WHITE)
        links = [
            self._door(
                "freezer_door",
                width,
                0.0,
                split,
                phys,
                "left",
                handle_z=f["freezer_handle"],
                force_bar=True,
            ),
            self._door(
                "fridge_door",
                width,
                split,
                H - split,
                phys,
                "left",
                handle_z=f["fridge_handle"],
                force_bar=True,
            ),
        ]
        x = self.p["room"]["wall_x"] - depth
        self.objects.append(
            SceneObject(name, "fridge", (x, y, 0.0), math.pi, Part("body", shapes), links)
        )

    def table(self, name):
        t = self.p["table"]
        sx, sy = t["size"]
        H, tt, leg = t["height"], t["top_thickness"], t["leg"]
        shapes = [box((sx, sy, tt), (0, 0, H - tt / 2), "tabletop", WOOD)]
        for ix in (-1, 1):
            for iy in (-1, 1):
                shapes.append(
                    box(
                        (leg, leg, H - tt),
                        (ix * (sx / 2 - leg), iy * (sy / 2 - leg), (H - tt) / 2),
                        "leg",
                        WOOD,
                    )
                )
        cx, cy = t["center"]
        self.objects.append(
            SceneObject(
                name, "table", (cx, cy, 0.0), float(t.get("yaw", 0.0)), Part("body", shapes)
            )
        )

    def room(self):
        r = self.p["room"]
        fx, fy = r["floor_size"]
        self.objects.append(
            SceneObject(
                "floor",
                "floor",
                (0.0, 0.0, 0.0),
                0.0,
                Part(
                    "floor", [box((fx, fy, 0.05), (0, 0, -0.025), "floor", FLOOR, faces=("+z",))]
                ),
                lateral_friction=0.8,
            )
        )
        wt = 0.1
        self.objects.append(
            SceneObject(
                "wall",
                "wall",
                (r["wall_x"], 0.0, 0.0),
                0.0,
                Part(
                    "wall",
                    [
                        box(
                            (wt, r["wall_width"], r["wall_height"]),
                            (wt / 2, 0, r["wall_height"] / 2),
                            "wall",
                            WHITE,
                            faces=("-x",),
                        )
                    ],
                ),
            )
        )

    def build(self) -> list[SceneObject]:
        p = self.p
        c = p["counter"]
        self.room()
        y = float(c["y_left"])
        self.fridge("fridge", y - p["fridge"]["width"] / 2)
        y -= p["fridge"]["width"] + c["gap"]
        kinds = list(c["unit_kinds"].keys())
        weights = list(c["unit_kinds"].values())
        deep = set(int(i) for i in c.get("deep_units", []))
        forced = {int(k): v for k, v in (c.get("forced_kinds") or {}).items()}
        for i in range(int(c["units"])):
            w = float(_rng_choice(self.rng, c["widths"]))
            kind = forced.get(i) or _rng_choice(self.rng, kinds, weights)
            depth = c["deep_depth"] if i in deep else c["depth"]
            self.base_unit(f"base_unit_{i}", y - w / 2, w, depth, kind)
            if p["wall_cabinets"]["enabled"]:
                self.wall_unit(f"wall_unit_{i}", y - w / 2, w)
            y -= w + c["gap"]
        self.tall_unit("tall_unit", y - p["tall_unit"]["width"] / 2)
        self.table("table")
        return self.objects


def generate_kitchen(params: dict, seed: int) -> SceneSpec:
    objs = _Kitchen(params, seed).build()
    return SceneSpec("kitchen", seed, objs, _robot_start(params), params)


# ---------------------------------------------------------------- stepping


def generate_stepping(params: dict, seed: int) -> SceneSpec:
    """Boards that look alike (some fixed, some loose), platforms and a flight of steps."""
    rng = np.random.default_rng(seed)
    objs: list[SceneObject] = []
    r = params["room"]
    fx, fy = r["floor_size"]
    objs.append(
        SceneObject(
            "floor",
            "floor",
            (0.0, 0.0, 0.0),
            0.0,
            Part("floor", [box((fx, fy, 0.05), (0, 0, -0.025), "floor", FLOOR, faces=("+z",))]),
            lateral_friction=0.9,
        )
    )
    b = params["boards"]
    n = int(b["count"])
    bl, bw, bt = b["size"]
    sx, sy = b["support_size"]
    sh = float(b["support_height"])
    ov = float(b["overhang"])
    # which boards are loose, and how, is drawn by the seed; the counts follow the fractions
    # exactly
    n_loose = int(math.floor(b["loose_fraction"] * n + 0.5))
    order = rng.permutation(n)
    loose_kind: dict[int, str] = {}
    kinds = list(b["loose_kinds"].items())
    counts = [int(math.floor(f / sum(v for _, v in kinds) * n_loose + 0.5)) for _, f in kinds]
    counts[0] += n_loose - sum(counts)
    k = 0
    for (kind, _), cnt in zip(kinds, counts):
        for _ in range(cnt):
            loose_kind[int(order[k])] = kind
            k += 1
    for i in range(n):
        y = (i - (n - 1) / 2) * b["spacing"] + float(b.get("lateral_offset", 0.0))
        near = float(b["distance"])
        # object frame: origin on the floor below the board's near edge, +x away from the robot
        support = box((sx, sy, sh), (ov + sx / 2, 0, sh / 2), "support", GREY)
        board = box((bl, bw, bt), (bl / 2, 0, sh + bt / 2), "board", BOARD)
        meta = {
            "station": [near - b["station_distance"], y - b["station_lateral"], 0.0],
            "overhang": ov,
            "press_point": [near + ov / 2, y, sh + bt],
        }
        if i in loose_kind:
            kind = loose_kind[i]
            fric = b["slide_friction"] if kind == "slide" else b["friction"]
            objs.append(
                SceneObject(
                    f"support_{i}",
                    "support",
                    (near, y, 0.0),
                    0.0,
                    Part("support", [support]),
                    lateral_friction=fric,
                )
            )
            # loose board: a free body whose frame is at its centre
            bshape = box((bl, bw, bt), (0, 0, 0), "board", BOARD)
            objs.append(
                SceneObject(
                    f"board_{i}",
                    "board",
                    (near + bl / 2, y, sh + bt / 2),
                    0.0,
                    Part("board", [bshape], mass=float(b["mass"])),
                    lateral_friction=fric,
                    meta=dict(meta, loose=kind),
                )
            )
        else:
            objs.append(
                SceneObject(
                    f"board_{i}",
                    "board",
                    (near, y, 0.0),
                    0.0,
                    Part("board", [support, board]),
                    lateral_friction=b["friction"],
                    meta=dict(meta, loose=None),
                )
            )
    for j, pl in enumerate(params.get("platforms", [])):
        px, py = pl["center"]
        lx, ly = pl["size"]
        objs.append(
            SceneObject(
                f"platform_{j}",
                "platform",
                (px, py, 0.0),
                float(pl.get("yaw", 0.0)),
                Part(
                    "platform",
                    [box((lx, ly, pl["height"]), (0, 0, pl["height"] / 2), "platform", GREY)],
                ),
            )
        )
    st = params.get("steps")
    if st:
        shapes = []
        for k in range(int(st["count"])):
            hgt = st["rise"] * (k + 1)
            shapes.append(
                box(
                    (st["run"], st["width"], hgt),
                    (st["run"] * (k + 0.5), 0, hgt / 2),
                    "step",
                    GREY,
                )
            )
        sx0, sy0 = st["start"]
        objs.append(
            SceneObject(
                "steps", "steps", (sx0, sy0, 0.0), float(st.get("yaw", 0.0)), Part("steps", shapes)
            )
        )
    return SceneSpec("stepping", seed, objs, _robot_start(params), params)


def _robot_start(params) -> dict:
    return {
        k: tuple(float(v) for v in val) for k, val in (params.get("robot_start") or {}).items()
    }


GENERATORS = {"kitchen": generate_kitchen, "stepping": generate_stepping}


def load_scene_params(name_or_path: str, overrides: Mapping | None = None) -> dict:
    return load_named_config("scene", name_or_path, SCENES, overrides)


def generate_scene(
    name_or_path: str = "kitchen", seed: int | None = None, overrides: Mapping | None = None
) -> SceneSpec:
    """Return the SceneSpec of ``config/scene_<name>.yaml``; ``seed`` None = the config's seed."""
    params = load_scene_params(name_or_path, overrides)
    kind = params.get("type", params.get("name"))
    if kind not in GENERATORS:
        raise ValueError(f"scene type {kind!r} unknown; expected one of {sorted(GENERATORS)}")
    s = int(params.get("seed", 0) if seed is None else seed)
    return GENERATORS[kind](params, s)


# ---------------------------------------------------------------- building in PyBullet


@dataclass
class _Template:
    """A ground-truth primitive in its part frame."""

    id: int
    object: str
    part: str
    role: str
    mobility: str
    kind: str
    data: dict


def _shape_pose(s: Shape) -> np.ndarray:
    return make_pose(s.xyz, rpy_matrix(*s.rpy))


def _box_faces(s: Shape):
    """(face name, centre, normal, u_half, v_half) in the SHAPE frame."""
    half = np.asarray(s.size, float) / 2
    out = []
    for name, (ax, sign) in FACE_AXES.items():
        n = np.zeros(3)
        n[ax] = sign
        c = n * half[ax]
        others = [i for i in range(3) if i != ax]
        u = np.zeros(3)
        u[others[0]] = half[others[0]]
        v = np.zeros(3)
        v[others[1]] = half[others[1]]
        out.append((name, c, n, u, v))
    return out


def _inside_box(points: np.ndarray, T_world_box: np.ndarray, size) -> np.ndarray:
    local = (points - T_world_box[:3, 3]) @ T_world_box[:3, :3]
    return np.all(np.abs(local) < np.asarray(size) / 2, axis=-1)


class BuiltScene:
    """A SceneSpec instantiated in a PyBullet client."""

    def __init__(self, spec: SceneSpec, client: int):
        import pybullet as p

        self.p = p
        self.spec = spec
        self.client = client
        self.bodies: dict[str, int] = {}
        self.link_index: dict[tuple[str, str], int] = {}
        self.scene_joints: dict[str, tuple[int, int, JointSpec]] = {}
        for obj in spec.objects:
            self._create(obj)
        self._templates = self._make_templates()
        # the scene as built: ground-truth affordances and base placement refer to this state
        self.initial_part_poses = {
            (o.name, pt.name): self.part_pose(o.name, pt.name) for o, pt in self._parts()
        }
        self.initial_primitives = self.primitives()

    # -- construction

    def _shape_arrays(self, shapes: list[Shape]):
        p = self.p
        types, radii, halfs, lengths, pos, orn = [], [], [], [], [], []
        for s in shapes:
            if s.kind == "box":
                types.append(p.GEOM_BOX)
                halfs.append([v / 2 for v in s.size])
                radii.append(0.0)
                lengths.append(0.0)
            elif s.kind == "cylinder":
                types.append(p.GEOM_CYLINDER)
                radii.append(s.size[0])
                lengths.append(s.size[1])
                halfs.append([0, 0, 0])
            elif s.kind == "sphere":
                types.append(p.GEOM_SPHERE)
                radii.append(s.size[0])
                lengths.append(0.0)
                halfs.append([0, 0, 0])
            else:
                raise ValueError(f"unknown shape kind {s.kind!r}")
            pos.append(list(s.xyz))
            orn.append(list(matrix_to_quat(rpy_matrix(*s.rpy))))
        col = p.createCollisionShapeArray(
            types,
            radii=radii,
            halfExtents=halfs,
            lengths=lengths,
            collisionFramePositions=pos,
            collisionFrameOrientations=orn,
            physicsClientId=self.client,
        )
        vis = p.createVisualShapeArray(
            types,
            radii=radii,
            halfExtents=halfs,
            lengths=lengths,
            visualFramePositions=pos,
            visualFrameOrientations=orn,
            physicsClientId=self.client,
        )
        return col, vis

    def _create(self, obj: SceneObject):
        p = self.p
        bcol, bvis = self._shape_arrays(obj.base.shapes)
        names = [obj.base.name]
        lm, lc, lv, lp, lo, lpar, lt, la = [], [], [], [], [], [], [], []
        for lk in obj.links:
            col, vis = self._shape_arrays(lk.shapes)
            parent = lk.parent or obj.base.name
            j = lk.joint
            lm.append(lk.mass)
            lc.append(col)
            lv.append(vis)
            lp.append(list(j.xyz))
            lo.append(list(matrix_to_quat(rpy_matrix(*j.rpy))))
            lpar.append(names.index(parent))  # 0 = base, k = k-th link (1-based in PyBullet)
            lt.append(p.JOINT_PRISMATIC if j.type == "prismatic" else p.JOINT_REVOLUTE)
            la.append(list(j.axis))
            names.append(lk.name)
        T = obj.pose()
        kwargs = {}
        if obj.links:
            n = len(obj.links)
            kwargs = dict(
                linkMasses=lm,
                linkCollisionShapeIndices=lc,
                linkVisualShapeIndices=lv,
                linkPositions=lp,
                linkOrientations=lo,
                linkInertialFramePositions=[[0, 0, 0]] * n,
                linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
                linkParentIndices=lpar,
                linkJointTypes=lt,
                linkJointAxis=la,
            )
        body = p.createMultiBody(
            obj.base.mass,
            bcol,
            bvis,
            list(T[:3, 3]),
            list(matrix_to_quat(T[:3, :3])),
            physicsClientId=self.client,
            **kwargs,
        )
        self.bodies[obj.name] = body
        self.link_index[obj.name, obj.base.name] = -1
        p.changeDynamics(
            body, -1, lateralFriction=obj.lateral_friction, physicsClientId=self.client
        )
        p.changeVisualShape(
            body, -1, rgbaColor=list(obj.base.shapes[0].color), physicsClientId=self.client
        )
        for k, lk in enumerate(obj.links):
            j = lk.joint
            self.link_index[obj.name, lk.name] = k
            self.scene_joints[f"{obj.name}/{lk.name}"] = (body, k, j)
            p.changeDynamics(
                body,
                k,
                lateralFriction=obj.lateral_friction,
                jointLowerLimit=j.lower,
                jointUpperLimit=j.upper,
                physicsClientId=self.client,
            )
            p.setJointMotorControl2(
                body,
                k,
                p.VELOCITY_CONTROL,
                targetVelocity=0.0,
                force=j.friction,
                physicsClientId=self.client,
            )
            p.changeVisualShape(
                body, k, rgbaColor=list(lk.shapes[0].color), physicsClientId=self.client
            )

    # -- poses

    def part_pose(self, obj: str, part: str) -> np.ndarray:
        """World pose of a part frame (the base's or a link's) in the current state."""
        p = self.p
        body = self.bodies[obj]
        k = self.link_index[obj, part]
        if k < 0:
            pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=self.client)
        else:
            st = p.getLinkState(
                body, k, computeForwardKinematics=True, physicsClientId=self.client
            )
            pos, orn = st[4], st[5]
        return make_pose(pos, quat_to_matrix(orn))

    def joint_positions(self) -> dict[str, float]:
        """``{"object/part": position}`` of every scene joint (m for drawers, rad for doors)."""
        return {
            name: float(self.p.getJointState(b, k, physicsClientId=self.client)[0])
            for name, (b, k, _) in self.scene_joints.items()
        }

    def set_joint_friction(self, name: str, force: float) -> None:
        """
        Set the dry friction (N or N m) of scene joint ``"object/part"``.

        A large force jams it: a stuck drawer, a locked door (what a pull must tell apart).
        """
        body, k, _ = self.scene_joints[name]
        self.p.setJointMotorControl2(
            body,
            k,
            self.p.VELOCITY_CONTROL,
            targetVelocity=0.0,
            force=float(force),
            physicsClientId=self.client,
        )

    def object_pose(self, obj: str) -> np.ndarray:
        o = self.spec.object(obj)
        return self.part_pose(obj, o.base.name)

    def _mobility(self, obj: SceneObject, part: Part) -> str:
        if part.joint is not None:
            return part.joint.type
        return "loose" if obj.loose else "static"

    def _parts(self):
        for obj in self.spec.objects:
            for part in [obj.base] + list(obj.links):
                yield obj, part

    # -- ground-truth templates

    def _make_templates(self) -> list[_Template]:
        solids = (
            []
        )  # (obj name, part name, shape index, T_world_shape, size) of every box, initial state
        for obj, part in self._parts():
            Tp = self.part_pose(obj.name, part.name)
            for i, s in enumerate(part.shapes):
                if s.kind == "box":
                    solids.append((obj.name, part.name, i, Tp @ _shape_pose(s), s.size))
        out: list[_Template] = []
        pid = 0
        eps = 0.003
        for obj, part in self._parts():
            Tp = self.part_pose(obj.name, part.name)
            mob = self._mobility(obj, part)
            for i, s in enumerate(part.shapes):
                if not s.export:
                    continue
                Ts = _shape_pose(s)
                if s.kind == "box":
                    for fname, c, n, u, v in _box_faces(s):
                        if s.faces is not None and fname not in s.faces:
                            continue
                        if 4 * np.linalg.norm(u) * np.linalg.norm(v) < 1e-4:
                            continue
                        # hidden if sample points just outside the face are all inside another
                        # solid
                        samples = (
                            np.array([
                                c + a * u + b * v
                                for a, b in (
                                    (0, 0),
                                    (0.6, 0.6),
                                    (-0.6, 0.6),
                                    (0.6, -0.6),
                                    (-0.6, -0.6),
                                )
                            ])
                            + eps * n
                        )
                        Tw = Tp @ Ts
                        sw = samples @ Tw[:3, :3].T + Tw[:3, 3]
                        covered = np.zeros(len(sw), bool)
                        for on, pn, si, Tb, size in solids:
                            if on == obj.name and pn == part.name and si == i:
                                continue
                            covered |= _inside_box(sw, Tb, size)
                        if covered.all():
                            continue
                        Tc = Ts.copy()
                        out.append(
                            _Template(
                                pid,
                                obj.name,
                                part.name,
                                s.role,
                                mob,
                                "plane",
                                {"T": Tc, "c": c, "n": n, "u": u, "v": v},
                            )
                        )
                        pid += 1
                elif s.kind == "cylinder":
                    out.append(
                        _Template(
                            pid,
                            obj.name,
                            part.name,
                            s.role,
                            mob,
                            "cylinder",
                            {"T": Ts, "radius": s.size[0], "length": s.size[1]},
                        )
                    )
                    pid += 1
                elif s.kind == "sphere":
                    out.append(
                        _Template(
                            pid,
                            obj.name,
                            part.name,
                            s.role,
                            mob,
                            "sphere",
                            {"T": Ts, "radius": s.size[0]},
                        )
                    )
                    pid += 1
        return out

    def primitives(self) -> list[PrimitiveTruth]:
        """
        Return the true primitives in the CURRENT state.

        For example with drawers moved, doors opened or boards tipped.
        """
        poses: dict[tuple[str, str], np.ndarray] = {}
        out = []
        for t in self._templates:
            key = (t.object, t.part)
            if key not in poses:
                poses[key] = self.part_pose(*key)
            T = poses[key] @ t.data["T"]
            R, o = T[:3, :3], T[:3, 3]
            if t.kind == "plane":
                prim = plane_from_face(
                    t.id, o + R @ t.data["c"], R @ t.data["n"], R @ t.data["u"], R @ t.data["v"]
                )
            elif t.kind == "cylinder":
                prim = Cylinder(
                    t.id,
                    o.copy(),
                    R[:, 2].copy(),
                    float(t.data["radius"]),
                    float(t.data["length"]),
                )
            else:
                prim = Sphere(t.id, o.copy(), float(t.data["radius"]))
            out.append(PrimitiveTruth(prim, t.object, t.part, t.role, t.mobility))
        return out

    def _pose(self, obj: str, part: str, initial: bool) -> np.ndarray:
        return self.initial_part_poses[obj, part] if initial else self.part_pose(obj, part)

    def mounting_normal(self, pid: int, initial: bool = False) -> np.ndarray:
        """Outward normal of the front a handle / knob is mounted on: its part's +x axis."""
        t = next(t for t in self._templates if t.id == pid)
        return self._pose(t.object, t.part, initial)[:3, 0].copy()

    def template(self, pid: int) -> _Template:
        return next(t for t in self._templates if t.id == pid)

    def obstacles(self, max_height: float, initial: bool = False) -> list[Footprint]:
        """
        Return the floor footprints of every box part that starts below ``max_height``.

        The footprints are oriented rectangles.
        """
        out = []
        for obj, part in self._parts():
            if obj.category in ("floor",):
                continue
            Tp = self._pose(obj.name, part.name, initial)
            for s in part.shapes:
                if s.kind != "box":
                    continue
                T = Tp @ _shape_pose(s)
                half = np.asarray(s.size) / 2
                corners = (
                    np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]) * half
                )
                cw = corners @ T[:3, :3].T + T[:3, 3]
                if cw[:, 2].min() >= max_height:
                    continue
                # furniture boxes stand upright (no roll / pitch): footprint = the box's x / y
                # extents
                yaw = math.atan2(T[1, 0], T[0, 0])
                out.append(
                    Footprint(
                        float(T[0, 3]),
                        float(T[1, 3]),
                        float(half[0]),
                        float(half[1]),
                        yaw,
                        f"{obj.name}/{part.name}",
                    )
                )
        return out

    def remove(self):
        for b in self.bodies.values():
            try:
                self.p.removeBody(b, physicsClientId=self.client)
            except Exception:  # noqa: BLE001 - the client may already be gone
                pass
        self.bodies.clear()
