"""
Synthetic organized point clouds of kitchen-like scenes, with ground truth.

A stand-in for the simulator's depth camera: boxes, cylinders and spheres
are triangulated (fine enough that facet error is a few micrometres), put
into an Open3D ``RaycastingScene`` and ray-cast from a pinhole camera. Every
pixel records which ground-truth surface it hit, so the visible points and
the visible area of each surface are known exactly.

Coordinates: world frame, z up, metres. The camera's optical frame follows
the ROS convention (x right, y down, z forward). Depth noise is Gaussian
along the ray with standard deviation ``noise_a + noise_b * z**2`` (z = depth),
a common model of structured-light / stereo sensors.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core.primitives import Cylinder, Plane, Sphere


@dataclass
class Camera:
    """
    A pinhole camera.

    ``rotation`` maps optical-frame vectors to the world (columns = x, y, z axes).
    """

    position: np.ndarray
    rotation: np.ndarray
    width: int = 640
    height: int = 480
    fx: float = 525.0
    fy: float = 525.0
    cx: float = 319.5
    cy: float = 239.5

    def ray_directions(self) -> np.ndarray:
        """Return unit ray directions in the world frame, shape (height, width, 3)."""
        u, v = np.meshgrid(np.arange(self.width), np.arange(self.height))
        d = np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones(u.shape)], axis=-1)
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        return d @ self.rotation.T


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Rotation (world <- optical) of a camera at ``eye`` looking at ``target``."""
    eye, target, up = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


@dataclass
class Surface:
    """
    One ground-truth surface.

    Its primitive and what it belongs to (``label``, e.g. 'handle').
    """

    primitive: Plane | Cylinder | Sphere
    label: str
    object_name: str


@dataclass
class Mesh:
    vertices: np.ndarray  # (V, 3)
    triangles: np.ndarray  # (T, 3) int
    surface_of_triangle: np.ndarray  # (T,) index into the scene's surfaces


@dataclass
class Scene:
    """Triangulated objects and their ground-truth surfaces."""

    meshes: list[Mesh] = field(default_factory=list)
    surfaces: list[Surface] = field(default_factory=list)

    def _add(self, vertices, triangles, tri_surface_local, surfaces: list[Surface]) -> None:
        base = len(self.surfaces)
        self.surfaces.extend(surfaces)
        self.meshes.append(
            Mesh(
                np.asarray(vertices, dtype=np.float64),
                np.asarray(triangles, dtype=np.int64),
                np.asarray(tri_surface_local, dtype=np.int64) + base,
            )
        )

    def add_box(self, lo, hi, name: str, label: str = "box", faces: str = "-x+x-y+y-z+z") -> None:
        """
        Add an axis-aligned box from corner ``lo`` to ``hi``.

        Every face is a ground-truth plane.
        """
        lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        c = np.array([
            [
                lo[0] if i & 1 == 0 else hi[0],
                lo[1] if i & 2 == 0 else hi[1],
                lo[2] if i & 4 == 0 else hi[2],
            ]
            for i in range(8)
        ])
        # (axis, side) -> corner indices in counter-clockwise order seen from outside
        quads = {
            (0, 0): [0, 4, 6, 2],
            (0, 1): [1, 3, 7, 5],
            (1, 0): [0, 1, 5, 4],
            (1, 1): [2, 6, 7, 3],
            (2, 0): [0, 2, 3, 1],
            (2, 1): [4, 5, 7, 6],
        }
        tris, tri_surf, surfs = [], [], []
        for (axis, side), q in quads.items():
            n = np.zeros(3)
            n[axis] = 1.0 if side else -1.0
            poly = c[q]
            surfs.append(
                Surface(
                    Plane(id=-1, normal=n, offset=-float(n @ poly[0]), polygon=poly), label, name
                )
            )
            k = len(surfs) - 1
            tris += [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]
            tri_surf += [k, k]
        self._add(c, tris, tri_surf, surfs)

    def add_cylinder(
        self,
        center,
        axis,
        radius: float,
        height: float,
        name: str,
        label: str = "cylinder",
        segments: int = 96,
        caps: bool = True,
    ) -> None:
        """
        Add a closed cylinder.

        The side is a ground-truth cylinder, each cap a ground-truth plane.
        """
        center = np.asarray(center, dtype=np.float64)
        a = np.asarray(axis, dtype=np.float64)
        a = a / np.linalg.norm(a)
        ref = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = np.cross(a, ref)
        u /= np.linalg.norm(u)
        v = np.cross(a, u)
        phi = np.arange(segments) * 2 * np.pi / segments
        ring = radius * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
        bottom = center - 0.5 * height * a + ring
        top = center + 0.5 * height * a + ring
        verts = [bottom, top]
        i = np.arange(segments)
        j = (i + 1) % segments
        tris = [np.stack([i, j, segments + j], 1), np.stack([i, segments + j, segments + i], 1)]
        tri_surf = [np.zeros(2 * segments, dtype=np.int64)]
        surfs = [
            Surface(
                Cylinder(id=-1, center=center, axis=a, radius=radius, height=height), label, name
            )
        ]
        if caps:
            cb, ct = 2 * segments, 2 * segments + 1
            verts.append(np.stack([center - 0.5 * height * a, center + 0.5 * height * a]))
            tris.append(np.stack([np.full(segments, cb), j, i], 1))
            tris.append(np.stack([np.full(segments, ct), segments + i, segments + j], 1))
            tri_surf += [np.full(segments, 1), np.full(segments, 2)]
            for sign, ring_pts in ((-1.0, bottom), (1.0, top)):
                n = sign * a
                surfs.append(
                    Surface(
                        Plane(
                            id=-1,
                            normal=n,
                            offset=-float(n @ ring_pts[0]),
                            polygon=ring_pts if sign > 0 else ring_pts[::-1],
                        ),
                        "cap",
                        name,
                    )
                )
        self._add(np.concatenate(verts), np.concatenate(tris), np.concatenate(tri_surf), surfs)

    def add_sphere(
        self,
        center,
        radius: float,
        name: str,
        label: str = "sphere",
        n_lat: int = 64,
        n_lon: int = 128,
    ) -> None:
        """Add a UV sphere; one ground-truth sphere."""
        center = np.asarray(center, dtype=np.float64)
        theta = np.linspace(0, np.pi, n_lat + 1)[1:-1]
        phi = np.arange(n_lon) * 2 * np.pi / n_lon
        t, p = np.meshgrid(theta, phi, indexing="ij")
        ring = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(
            -1, 3
        )
        verts = np.concatenate([ring, [[0, 0, 1], [0, 0, -1]]]) * radius + center
        north, south = len(ring), len(ring) + 1
        tris = []
        j = np.arange(n_lon)
        jn = (j + 1) % n_lon
        tris.append(np.stack([np.full(n_lon, north), j, jn], 1))
        for r in range(n_lat - 2):
            a, b = r * n_lon + j, r * n_lon + jn
            c, d = (r + 1) * n_lon + j, (r + 1) * n_lon + jn
            tris += [np.stack([a, c, b], 1), np.stack([b, c, d], 1)]
        last = (n_lat - 2) * n_lon
        tris.append(np.stack([np.full(n_lon, south), last + jn, last + j], 1))
        tris = np.concatenate(tris)
        self._add(
            verts,
            tris,
            np.zeros(len(tris), dtype=np.int64),
            [Surface(Sphere(id=-1, center=center, radius=radius), label, name)],
        )


@dataclass
class Frame:
    """
    One rendered frame.

    ``points``: (H, W, 3) float32 world coordinates, NaN where nothing was hit
    (or the pixel dropped out); ``surface``: (H, W) index into
    ``scene.surfaces`` (-1 = no hit); ``true_points``: noise-free hits;
    ``pixel_area``: (H, W) area of the surface patch seen by each pixel, m^2;
    ``incidence_cos``: (H, W) cosine of the angle between ray and surface normal.
    """

    points: np.ndarray
    true_points: np.ndarray
    surface: np.ndarray
    pixel_area: np.ndarray
    camera: Camera
    scene: Scene
    incidence_cos: np.ndarray | None = (
        None  # (H, W) |cos| of the angle between ray and surface normal
    )

    def visible_area(self, max_incidence_deg: float | None = None) -> np.ndarray:
        """
        Visible area (m^2) of every ground-truth surface.

        With ``max_incidence_deg`` only pixels that see their surface at most
        that obliquely count (a surface seen edge-on has a large area per
        pixel but is barely observed).
        """
        ok = self.surface >= 0
        if max_incidence_deg is not None and self.incidence_cos is not None:
            ok &= self.incidence_cos >= np.cos(np.radians(max_incidence_deg))
        return np.bincount(
            self.surface[ok], weights=self.pixel_area[ok], minlength=len(self.scene.surfaces)
        )

    def visible_pixels(self) -> np.ndarray:
        ok = self.surface >= 0
        return np.bincount(self.surface[ok], minlength=len(self.scene.surfaces))


def render(
    scene: Scene,
    camera: Camera,
    *,
    noise_a: float = 0.0005,
    noise_b: float = 0.001,
    dropout: float = 0.0,
    outliers: float = 0.0,
    max_depth: float = 8.0,
    rng: np.random.Generator | int | None = 0,
) -> Frame:
    """
    Ray-cast ``scene`` from ``camera``; see the module docstring for the noise model.

    ``dropout``: fraction of valid pixels turned into NaN; ``outliers``: fraction of
    valid pixels moved to a uniformly random depth in [0.3, max_depth].
    """
    import open3d as o3d

    rng = np.random.default_rng(rng)
    rc = o3d.t.geometry.RaycastingScene()
    lookup = []
    for mesh in scene.meshes:
        rc.add_triangles(
            o3d.core.Tensor(mesh.vertices.astype(np.float32)),
            o3d.core.Tensor(mesh.triangles.astype(np.uint32)),
        )
        lookup.append(mesh.surface_of_triangle)
    dirs = camera.ray_directions()
    h, w = dirs.shape[:2]
    origin = np.broadcast_to(np.asarray(camera.position, dtype=np.float64), dirs.shape)
    rays = np.concatenate([origin, dirs], axis=-1).reshape(-1, 6).astype(np.float32)
    ans = rc.cast_rays(o3d.core.Tensor(rays))
    t = ans["t_hit"].numpy().astype(np.float64)
    geom = ans["geometry_ids"].numpy().astype(np.int64)
    prim = ans["primitive_ids"].numpy().astype(np.int64)
    normals = ans["primitive_normals"].numpy().astype(np.float64)
    hit = np.isfinite(t) & (t <= max_depth)
    surface = np.full(t.shape, -1, dtype=np.int64)
    offsets = np.cumsum([0] + [len(x) for x in lookup])
    flat_lookup = np.concatenate(lookup)
    surface[hit] = flat_lookup[offsets[geom[hit]] + prim[hit]]
    d = dirs.reshape(-1, 3)
    optical_z = camera.rotation[:, 2]
    cos_alpha = d @ optical_z
    depth = t * cos_alpha
    true_pts = np.full((t.size, 3), np.nan)
    true_pts[hit] = camera.position + d[hit] * t[hit, None]
    cos_theta = np.abs(np.sum(normals * d, axis=1))
    area = np.zeros(t.size)
    area[hit] = (
        depth[hit] ** 2
        * cos_alpha[hit]
        / (camera.fx * camera.fy * np.maximum(cos_theta[hit], 1e-3))
    )
    sigma = noise_a + noise_b * depth**2
    t_noisy = t + np.where(
        hit, rng.standard_normal(t.size) * sigma / np.maximum(cos_alpha, 1e-6), 0.0
    )
    valid = hit.copy()
    if outliers > 0:
        out = valid & (rng.random(t.size) < outliers)
        t_noisy[out] = rng.uniform(0.3, max_depth, int(out.sum())) / cos_alpha[out]
    if dropout > 0:
        valid &= rng.random(t.size) >= dropout
    pts = np.full((t.size, 3), np.nan)
    pts[valid] = camera.position + d[valid] * t_noisy[valid, None]
    return Frame(
        points=pts.reshape(h, w, 3).astype(np.float32),
        true_points=true_pts.reshape(h, w, 3),
        surface=surface.reshape(h, w),
        pixel_area=area.reshape(h, w),
        camera=camera,
        scene=scene,
        incidence_cos=np.where(hit, cos_theta, 0.0).reshape(h, w),
    )


def _handle(scene: Scene, center, axis, radius, length, standoff_dir, standoff, name) -> None:
    """Add a handle bar (ground-truth label 'handle') on two posts (label 'post')."""
    center = np.asarray(center, dtype=np.float64)
    axis = np.asarray(axis, dtype=np.float64)
    sdir = np.asarray(standoff_dir, dtype=np.float64)
    scene.add_cylinder(center, axis, radius, length, f"{name}_bar", label="handle")
    post_r = 0.4 * radius
    for k, s in enumerate((-1.0, 1.0)):
        p = center + s * (0.5 * length - 2.0 * radius) * axis - 0.5 * standoff * sdir
        scene.add_cylinder(p, sdir, post_r, standoff, f"{name}_post{k}", label="post", segments=32)


def kitchen_scene(seed: int = 0) -> Scene:
    """
    Build a kitchen scene.

    Floor, walls, a counter with doors and handle bars, wall cabinets, a ball, a pot, a bottle.

    ``seed`` varies the handle sizes (radius 1-2 cm, length 10-40 cm), their
    orientation and placement, and the objects on the counter.
    """
    rng = np.random.default_rng(seed)
    s = Scene()
    s.add_box([-3.0, -1.0, -0.05], [3.0, 4.0, 0.0], "floor", label="floor")
    s.add_box([-3.0, 2.4, 0.0], [3.0, 2.5, 2.6], "back_wall", label="wall")
    s.add_box([-1.75, -1.0, 0.0], [-1.65, 2.4, 2.6], "side_wall", label="wall")
    # base cabinets: body, recessed plinth, counter top, four doors with handles
    s.add_box([-1.2, 1.8, 0.1], [1.2, 2.4, 0.86], "base_body", label="cabinet")
    s.add_box([-1.2, 1.86, 0.0], [1.2, 2.4, 0.1], "plinth", label="cabinet")
    s.add_box([-1.25, 1.75, 0.86], [1.25, 2.4, 0.9], "counter", label="counter")
    door_w = 0.6
    for i in range(4):
        x0 = -1.2 + i * door_w + 0.003
        x1 = x0 + door_w - 0.006
        s.add_box([x0, 1.78, 0.105], [x1, 1.8, 0.855], f"door{i}", label="door")
        radius = float(rng.uniform(0.01, 0.02))
        standoff = 0.035 + radius
        if rng.random() < 0.5:  # horizontal bar near the top
            length = float(rng.uniform(0.12, 0.4))
            length = min(length, door_w - 0.1)
            c = [
                0.5 * (x0 + x1) + rng.uniform(-0.02, 0.02),
                1.78 - standoff,
                0.78 + rng.uniform(-0.02, 0.01),
            ]
            _handle(s, c, [1, 0, 0], radius, length, [0, -1, 0], standoff, f"door{i}_handle")
        else:  # vertical bar near the opening edge
            length = float(rng.uniform(0.15, 0.4))
            edge = x1 - 0.06 if i % 2 == 0 else x0 + 0.06
            c = [edge, 1.78 - standoff, 0.82 - 0.5 * length - 0.03]
            _handle(s, c, [0, 0, 1], radius, length, [0, -1, 0], standoff, f"door{i}_handle")
    # wall cabinets with vertical handles
    s.add_box([-1.2, 2.05, 1.5], [1.2, 2.4, 2.2], "wall_cabinet", label="cabinet")
    for i in range(3):
        w = 0.8
        x0 = -1.2 + i * w + 0.003
        x1 = x0 + w - 0.006
        s.add_box([x0, 2.03, 1.505], [x1, 2.05, 2.195], f"wdoor{i}", label="door")
        radius = float(rng.uniform(0.01, 0.02))
        length = float(rng.uniform(0.1, 0.3))
        standoff = 0.03 + radius
        edge = x1 - 0.07 if i % 2 == 0 else x0 + 0.07
        _handle(
            s,
            [edge, 2.03 - standoff, 1.56 + 0.5 * length],
            [0, 0, 1],
            radius,
            length,
            [0, -1, 0],
            standoff,
            f"wdoor{i}_handle",
        )
    # objects on the counter
    ball_r = float(rng.uniform(0.05, 0.08))
    s.add_sphere([0.45 + rng.uniform(-0.1, 0.1), 2.0, 0.9 + ball_r], ball_r, "ball")
    pot_r, pot_h = float(rng.uniform(0.08, 0.12)), float(rng.uniform(0.1, 0.16))
    s.add_cylinder(
        [-0.5 + rng.uniform(-0.1, 0.1), 2.1, 0.9 + 0.5 * pot_h],
        [0, 0, 1],
        pot_r,
        pot_h,
        "pot",
        label="pot",
    )
    bot_r, bot_h = 0.035, 0.25
    s.add_cylinder(
        [0.05, 2.2, 0.9 + 0.5 * bot_h], [0, 0, 1], bot_r, bot_h, "bottle", label="bottle"
    )
    return s


def kitchen_camera(seed: int | None = None, width: int = 640, height: int = 480) -> Camera:
    """
    Return a head camera 1.6 m in front of the base cabinets at 1.5 m height.

    It looks at the counter.

    With a ``seed`` the eye and target are jittered by a few centimetres.
    """
    eye = np.array([0.0, 0.2, 1.5])
    target = np.array([0.0, 2.0, 0.85])
    if seed is not None:
        rng = np.random.default_rng(seed + 1000)
        eye = eye + rng.uniform(-0.1, 0.1, 3)
        target = target + rng.uniform(-0.1, 0.1, 3)
    f = 525.0 * width / 640.0
    return Camera(
        position=eye,
        rotation=look_at(eye, target),
        width=width,
        height=height,
        fx=f,
        fy=f,
        cx=(width - 1) / 2.0,
        cy=(height - 1) / 2.0,
    )


def kitchen_frame(seed: int = 0, *, camera_seed: int | None = None, **render_kw) -> Frame:
    """Render :func:`kitchen_scene` (``seed``) from :func:`kitchen_camera` (``camera_seed``)."""
    return render(kitchen_scene(seed), kitchen_camera(camera_seed), rng=seed, **render_kw)
