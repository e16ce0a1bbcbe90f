"""
Parameters of the primitive extractor, loaded from config/primitive_extractor.yaml.

The YAML file (ROS 2 parameter-file form, ``primitive_extractor:
ros__parameters: {...}``) is the single source of the defaults: the
dataclass below declares each parameter's name, type, description and valid
range, never its value. A node declares one ROS parameter per entry of
:func:`param_specs` and builds an :class:`ExtractorParams` from the values
it got with :meth:`ExtractorParams.from_dict`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from ..paths import config_path, load_yaml

NODE_NAME = "primitive_extractor"
CONFIG_FILE = "primitive_extractor.yaml"
# Keys of the node's parameter file that are the node's own, not extraction parameters.
NODE_KEYS = ("autostart",)
_INF = 1e9  # "no upper bound" (finite, so it fits a ROS FloatingPointRange)


class ParameterError(ValueError):
    """An invalid, missing or unknown extractor parameter."""


def _p(description: str, lo=None, hi=None):
    """Field metadata: a description and an optional closed range [lo, hi]."""
    return field(metadata={"description": description, "range": None if lo is None else (lo, hi)})


@dataclass(frozen=True)
class ExtractorParams:
    """
    Every threshold of the pipeline (lengths in metres, angles in degrees).

    See docs/perception.md.
    """

    # ---- input
    max_points: int = _p(
        "clouds with more points are rejected (checked before any copy)", 1, 1 << 31
    )
    min_range: float = _p("points nearer the sensor origin are dropped", 0.0, 100.0)
    max_range: float = _p(
        "points farther from the sensor origin are dropped; bounds the voxel grids", 0.01, 100.0
    )
    sensor_origin: list = _p(
        "[x, y, z] of the sensor in the cloud's frame; plane normals point towards it"
    )
    random_seed: int = _p(
        "RANSAC seed: the same cloud always gives the same primitives", 0, 2**31 - 1
    )
    reuse_identical: bool = _p(
        "a cloud bit-identical to the previous one (same points, same sensor pose) reuses its "
        "primitives instead of extracting them again (the result is the same: the pipeline is "
        "deterministic); ids are still tracked"
    )
    max_frames: int = _p(
        "clouds the node processes before it ignores further ones (0 = every cloud); 1 = "
        "perceive the scene once, as in the paper's kitchen experiment",
        0,
        2**31 - 1,
    )
    world_frame: str = _p(
        "node: frame of the world; clouds in another frame are in the camera's frame, moved into "
        "this one with the camera pose, and the primitives are published in it"
    )
    camera_pose_source: str = _p(
        "node: the camera pose of camera-frame clouds: 'topic' (/camera/pose of the cloud's "
        "stamp, else the newest) or 'parameter' (camera_position, camera_orientation)"
    )
    camera_position: list = _p(
        "node: [x, y, z] of a static camera in world_frame (camera_pose_source 'parameter')"
    )
    camera_orientation: list = _p(
        "node: quaternion [x, y, z, w] of a static camera in world_frame (optical frame -> world)"
    )
    pose_wait: float = _p(
        "node: wall seconds a cloud waits for the /camera/pose of its stamp before the newest pose"
        " is used (a busy machine delivers the two topics seconds apart)",
        0.0,
        600.0,
    )
    start_time: float = _p(
        "the node ignores clouds stamped before this time, seconds (0 = none); with "
        "max_frames 1 it picks a frame of a recorded session deterministically",
        0.0,
        1e12,
    )
    # ---- sensor model (perception/sensor.py): expected depth error sigma(r) at range r
    sensor_noise_base: float = _p(
        "depth noise of the sensor at range 0 (m): sigma_n = base + quadratic r^2", 0.0, 1.0
    )
    sensor_noise_quadratic: float = _p("depth noise growth with the squared range (1/m)", 0.0, 1.0)
    sensor_quantization_quadratic: float = _p(
        "depth quantization step q = this x r^2 (1/m; Kinect v1: 2.9e-3); "
        "sigma = sqrt(sigma_n^2 + q^2 / 12)",
        0.0,
        1.0,
    )
    # ---- plane stage (coarse voxel grid)
    plane_voxel_size: float = _p("voxel edge of the coarse grid of the plane stage", 0.001, 1.0)
    plane_max_coarse_points: int = _p(
        "more coarse points are randomly thinned to this for the plane stage (time bound)",
        100,
        100000000,
    )
    plane_normal_radius: float = _p(
        "Open3D normal estimation radius on the coarse grid", 0.001, 1.0
    )
    plane_normal_max_nn: int = _p(
        "Open3D normal estimation neighbour limit on the coarse grid", 3, 1000
    )
    plane_normal_steps: float = _p(
        "where the sensor's depth step q(r) is coarse, coarse normals are taken over a "
        "neighbourhood at least this many steps wide (0 = never)",
        0.0,
        100.0,
    )
    plane_normal_max_scale: float = _p("... on grid cells of at most this size (m)", 0.001, 10.0)
    plane_distance_threshold: float = _p(
        "plane RANSAC inlier distance (coarse points): minimum; beyond it "
        "plane_noise_sigmas x the sensor model's sigma at the point's range",
        1e-4,
        1.0,
    )
    plane_normal_threshold_deg: float = _p(
        "coarse inlier normals must lie within this angle of the plane", 0.1, 90.0
    )
    plane_ransac_n: int = _p(
        "points per plane RANSAC hypothesis (3: the plane through them; more: least squares)",
        3,
        100,
    )
    plane_ransac_iterations: int = _p(
        "plane RANSAC hypotheses per plane (all scored at once)", 1, 100000
    )
    plane_ransac_sample: int = _p(
        "plane RANSAC runs on at most this many random coarse points", 3, 10000000
    )
    plane_min_inliers: int = _p("coarse points of an accepted plane component", 3, 10000000)
    plane_component_cell: float = _p(
        "grid cell splitting a RANSAC plane into connected components", 0.001, 1.0
    )
    plane_component_steps: float = _p(
        "... at least this many depth steps q(r) of the sensor at the plane's far "
        "end (lines of a quantized far floor stay connected)",
        0.0,
        100.0,
    )
    plane_point_threshold: float = _p(
        "full-resolution plane membership distance: minimum (the distance is also at "
        "least plane_noise_sigmas x the sensor model's sigma at the point's range)",
        1e-4,
        1.0,
    )
    plane_point_threshold_max: float = _p(
        "full-resolution plane membership distance: maximum", 1e-4, 1.0
    )
    plane_noise_sigmas: float = _p(
        "membership distance = this many sigmas of the plane's measured noise", 0.0, 100.0
    )
    plane_noise_stride: int = _p(
        "every n-th point measures a plane's noise (1.4826 x median |distance|)", 1, 1000000
    )
    plane_min_voxel_members: int = _p(
        "plane members fewer than this in their coarse voxel do not shape the "
        "polygon or the curvature test (stray points)",
        1,
        1000000,
    )
    plane_grow_cells: int = _p(
        "a plane claims points up to this many coarse cells beyond its RANSAC inliers", 0, 100
    )
    plane_fit_stride: int = _p(
        "the least-squares plane refit uses every n-th member point", 1, 1000000
    )
    plane_max_curvature: float = _p("planes bending more than this (1/m) ...", 0.0, _INF)
    plane_max_sag: float = _p(
        "... by more than this across the patch are rejected as curved", 0.0, _INF
    )
    plane_curvature_sample: int = _p(
        "member points per plane used for the curvature fit", 6, 10000000
    )
    plane_min_area: float = _p("convex-hull area of an accepted plane (m^2)", 0.0, _INF)
    plane_min_width: float = _p(
        "short side of an accepted plane's minimum-area bounding rectangle", 0.0, _INF
    )
    plane_min_fill: float = _p(
        "a plane whose solid voxels fill less than this fraction of their convex hull is "
        "cut into parts that do (non-convex surfaces: an L-shaped counter top); 0 = never",
        0.0,
        1.0,
    )
    plane_split_cell: float = _p(
        "grid cell of that fill test and of the cuts (at least plane_voxel_size x 1.5, "
        "so that every cell under a surface holds a voxel)",
        0.005,
        1.0,
    )
    plane_split_max_depth: int = _p(
        "a plane is cut at most this many times in a row (up to 2^n parts); 0 = never", 0, 16
    )
    plane_max_planes: int = _p("the plane stage stops after this many planes", 0, 100000)
    plane_max_failures: int = _p(
        "the plane stage stops after this many consecutive rejected RANSAC planes", 0, 100000
    )
    # ---- object stage (fine voxel grid on the points no plane explains)
    object_voxel_size: float = _p("voxel edge of the fine grid of the object stage", 0.0005, 1.0)
    object_normal_radius: float = _p(
        "Open3D normal estimation radius on the fine grid", 0.0005, 1.0
    )
    object_normal_max_nn: int = _p(
        "Open3D normal estimation neighbour limit on the fine grid", 3, 1000
    )
    object_max_points: int = _p(
        "fine points beyond this are randomly thinned before clustering (time bound)",
        100,
        100000000,
    )
    cluster_voxel_size: float = _p(
        "DBSCAN runs on a grid of this size over the fine points (<= object_voxel_size:"
        " on the fine points)",
        0.0,
        1.0,
    )
    cluster_eps: float = _p("Open3D DBSCAN neighbourhood radius", 0.0005, 1.0)
    cluster_min_points: int = _p("Open3D DBSCAN core-point neighbourhood size", 1, 100000)
    cluster_min_size: int = _p("clusters with fewer fine points are not fitted", 4, 10000000)
    cluster_max_size: int = _p("clusters with more fine points are not fitted", 4, 10000000)
    cluster_max_count: int = _p(
        "at most this many clusters are fitted (the largest ones)", 0, 1000000
    )
    max_primitives_per_cluster: int = _p("sequential cylinder / sphere fits per cluster", 0, 1000)
    fit_score_points: int = _p(
        "RANSAC hypotheses are scored on at most this many points", 10, 1000000
    )
    fit_min_pair_angle_deg: float = _p(
        "cylinder samples need normals at least this far apart", 0.1, 90.0
    )
    fit_refine_iterations: int = _p(
        "Gauss-Newton iterations of the least-squares refinements", 1, 1000
    )
    fit_candidates: int = _p(
        "the best this many cylinder hypotheses are refined in turn until one is accepted", 1, 1000
    )
    fit_min_score: float = _p(
        "cylinder hypotheses explaining less than this fraction of the scored points are "
        "not refined",
        0.0,
        1.0,
    )
    fit_refine_rounds: int = _p(
        "inlier re-selection + least-squares rounds on the fine points (then one on "
        "the full-resolution points)",
        1,
        100,
    )
    fit_min_inlier_ratio: float = _p(
        "the first model of a cluster must explain this fraction of it", 0.0, 1.0
    )
    fit_noise_sigmas: float = _p(
        "fit distance thresholds grow to this many sigmas of the measured noise", 0.0, 100.0
    )
    fit_distance_threshold_max: float = _p("... but not beyond this", 1e-4, 1.0)
    fit_convex_only: bool = _p(
        "cylinders and spheres must bulge towards the sensor (no concave fits)"
    )
    fit_removal_factor: float = _p(
        "after a fit, cluster points within this x its threshold are removed", 1.0, 100.0
    )
    cylinder_enabled: bool = _p("fit cylinders")
    cylinder_distance_threshold: float = _p(
        "cylinder inlier distance |distance to axis - radius| (minimum)", 1e-4, 1.0
    )
    cylinder_normal_threshold_deg: float = _p(
        "cylinder inlier normal vs radial direction", 0.1, 90.0
    )
    cylinder_ransac_iterations: int = _p("cylinder RANSAC hypotheses", 1, 100000)
    cylinder_min_inliers: int = _p("fine points of an accepted cylinder", 5, 10000000)
    cylinder_radius_min: float = _p("smallest cylinder radius", 1e-4, 100.0)
    cylinder_radius_max: float = _p("largest cylinder radius", 1e-4, 100.0)
    cylinder_min_height: float = _p("shortest cylinder", 0.0, 100.0)
    cylinder_max_gap: float = _p(
        "a cylinder's extent is its longest run of inliers without a wider gap", 0.0, 100.0
    )
    cylinder_min_arc_deg: float = _p(
        "inliers must cover this arc of the circumference", 0.0, 360.0
    )
    cylinder_min_silhouette: float = _p(
        "inliers must span this fraction of the diameter seen from the sensor", 0.0, 1.0
    )
    cylinder_min_radius_sigmas: float = _p(
        "a cylinder's radius must be at least this many sigmas of the sensor "
        "model's depth error at its range",
        0.0,
        100.0,
    )
    cylinder_silhouette_spacing: float = _p(
        "the silhouette width counts this many sample spacings (median "
        "nearest-neighbour distance of the inliers) on top of the inliers' "
        "width",
        0.0,
        10.0,
    )
    sphere_enabled: bool = _p("fit spheres")
    sphere_distance_threshold: float = _p(
        "sphere inlier distance |distance to centre - radius| (minimum)", 1e-4, 1.0
    )
    sphere_normal_threshold_deg: float = _p("sphere inlier normal vs radial direction", 0.1, 90.0)
    sphere_ransac_iterations: int = _p("sphere RANSAC hypotheses", 1, 100000)
    sphere_min_inliers: int = _p("fine points of an accepted sphere", 5, 10000000)
    sphere_radius_min: float = _p("smallest sphere radius", 1e-4, 100.0)
    sphere_radius_max: float = _p("largest sphere radius", 1e-4, 100.0)
    sphere_min_cone_deg: float = _p(
        "inlier normals of a sphere must spread at least this much", 0.0, 180.0
    )
    sphere_min_isotropy: float = _p(
        "a sphere's inlier directions must spread in two directions (1: round)", 0.0, 1.0
    )
    sphere_min_radius_sigmas: float = _p(
        "a sphere's radius must be at least this many sigmas of the sensor model's "
        "depth error at its range",
        0.0,
        100.0,
    )
    sphere_skip_ratio: float = _p(
        "no sphere is tried if a cylinder explains this fraction of the cluster", 0.0, _INF
    )
    sphere_stub_ratio: float = _p(
        "a sphere is dropped if a cylinder of any height explains this fraction of its inliers",
        0.0,
        _INF,
    )
    sphere_preference: float = _p(
        "a sphere wins if its inliers >= this x the cylinder's", 0.0, _INF
    )
    # ---- tracking (stable ids across frames)
    track_position_tolerance: float = _p(
        "tracking: centroid / centre distance for a match", 1e-6, 100.0
    )
    track_angle_tolerance_deg: float = _p("tracking: normal / axis angle for a match", 0.01, 90.0)
    track_offset_tolerance: float = _p(
        "tracking: plane offset difference for a match", 1e-6, 100.0
    )
    track_radius_tolerance: float = _p("tracking: radius difference for a match", 1e-6, 100.0)
    track_max_missed_frames: int = _p(
        "tracking: a track survives this many frames without a match", 0, 1000000
    )

    # ------------------------------------------------------------------ construction

    @classmethod
    def names(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    @classmethod
    def from_dict(
        cls, values: dict, *, defaults: "ExtractorParams | None" = None
    ) -> "ExtractorParams":
        """
        Build and validate from a flat mapping; missing keys come from ``defaults`` (if given).

        Unknown keys, missing keys without defaults, wrong types and values
        out of range raise :class:`ParameterError`.
        """
        unknown = sorted(set(values) - set(cls.names()))
        if unknown:
            raise ParameterError(f"unknown {NODE_NAME} parameter(s): {unknown}")
        merged = asdict(defaults) if defaults is not None else {}
        merged.update(values)
        missing = [n for n in cls.names() if n not in merged]
        if missing:
            raise ParameterError(f"missing {NODE_NAME} parameter(s): {missing}")
        params = cls(**{f.name: _coerce(f.name, f.type, merged[f.name]) for f in fields(cls)})
        params.validate()
        return params

    def replace(self, **changes) -> "ExtractorParams":
        """Return a copy with some values changed (validated)."""
        return ExtractorParams.from_dict(changes, defaults=self)

    def as_dict(self) -> dict:
        return asdict(self)

    def validate(self) -> None:
        """Ranges from the field metadata, then the relations between parameters."""
        for f in fields(self):
            rng = f.metadata.get("range")
            value = getattr(self, f.name)
            if rng is not None and not rng[0] <= value <= rng[1]:
                raise ParameterError(f"{f.name} = {value} is outside [{rng[0]}, {rng[1]}]")
        if len(self.sensor_origin) != 3 or not all(math.isfinite(v) for v in self.sensor_origin):
            raise ParameterError(
                f"sensor_origin must be 3 finite numbers, got {self.sensor_origin}"
            )
        if self.camera_pose_source not in ("topic", "parameter"):
            raise ParameterError(
                "camera_pose_source must be 'topic' or 'parameter', got"
                f" {self.camera_pose_source!r}"
            )
        if (
            len(self.camera_position) != 3
            or len(self.camera_orientation) != 4
            or not all(math.isfinite(v) for v in [*self.camera_position, *self.camera_orientation])
            or not any(self.camera_orientation)
        ):
            raise ParameterError(
                "camera_position must be 3 finite numbers and camera_orientation a non-zero "
                f"quaternion x y z w, got {self.camera_position} and {self.camera_orientation}"
            )
        pairs = [
            ("min_range", "max_range", True),
            ("plane_point_threshold", "plane_point_threshold_max", False),
            ("cylinder_radius_min", "cylinder_radius_max", False),
            ("sphere_radius_min", "sphere_radius_max", False),
            ("cluster_min_size", "cluster_max_size", False),
        ]
        for lo, hi, strict in pairs:
            a, b = getattr(self, lo), getattr(self, hi)
            if a > b or (strict and a == b):
                raise ParameterError(f"need {lo} {'<' if strict else '<='} {hi}, got {a} and {b}")
        # voxel keys are int64: the grid over the range cube must fit comfortably
        if (2 * self.max_range / min(self.plane_voxel_size, self.object_voxel_size)) ** 3 > 2**62:
            raise ParameterError("max_range / voxel size too large for the voxel grid")


def _coerce(name: str, typ, value):
    typ = typ if isinstance(typ, str) else typ.__name__
    if typ == "bool":
        if not isinstance(value, bool):
            raise ParameterError(f"{name} must be a boolean, got {value!r}")
        return value
    if typ == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f"{name} must be an integer, got {value!r}")
        return value
    if typ == "float":
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            raise ParameterError(f"{name} must be a finite number, got {value!r}")
        return float(value)
    if typ == "str":
        if not isinstance(value, str):
            raise ParameterError(f"{name} must be a string, got {value!r}")
        return value
    if typ == "list":
        if not isinstance(value, (list, tuple)) or any(
            isinstance(v, bool) or not isinstance(v, (int, float)) for v in value
        ):
            raise ParameterError(f"{name} must be a list of numbers, got {value!r}")
        return [float(v) for v in value]
    raise ParameterError(f"{name}: unsupported parameter type {typ}")  # pragma: no cover


def read_param_file(path, node_name: str = NODE_NAME) -> dict:
    """Return the flat ``ros__parameters`` mapping of ``node_name`` in a ROS 2 parameter file."""
    data = load_yaml(path)
    try:
        values = data[node_name]["ros__parameters"]
    except (KeyError, TypeError) as exc:
        raise ParameterError(f"{path}: no {node_name}: ros__parameters: section") from exc
    if not isinstance(values, dict):
        raise ParameterError(f"{path}: {node_name}.ros__parameters must be a mapping")
    return values


def load_params(
    path: str | Path | None = None, overrides: dict | None = None, sensor: str | None = None
) -> ExtractorParams:
    """
    Load the extractor parameters.

    Defaults from config/primitive_extractor.yaml (or ``path``), then a sensor preset, then
    ``overrides``.

    The file must define every parameter (it is the source of the defaults);
    ``sensor`` names a ``config/sensor_<name>.yaml`` (:data:`SENSORS`).
    """
    path = Path(path) if path is not None else config_path(CONFIG_FILE)
    values = {k: v for k, v in read_param_file(path).items() if k not in NODE_KEYS}
    if sensor is not None:
        values.update(sensor_preset(sensor))
    params = ExtractorParams.from_dict(values)
    return params.replace(**overrides) if overrides else params


SENSORS = ("simulator", "kinect_v1", "stereo")


def sensor_preset(name: str) -> dict:
    """
    Return the sensor-model parameters of ``config/sensor_<name>.yaml``.

    Names in :data:`SENSORS`.
    """
    if name not in SENSORS:
        raise ParameterError(f"unknown sensor {name!r} (known: {', '.join(SENSORS)})")
    return dict(read_param_file(config_path(f"sensor_{name}.yaml")))


@dataclass(frozen=True)
class ParamSpec:
    """What a node needs to declare one parameter: name, default, description, range (or None)."""

    name: str
    default: object
    description: str
    range: tuple | None


def param_specs(params: ExtractorParams | None = None) -> list[ParamSpec]:
    """
    Return one :class:`ParamSpec` per parameter.

    Defaults from ``params`` (default: the config file).
    """
    params = params if params is not None else load_params()
    out = []
    for f in fields(ExtractorParams):
        rng = f.metadata.get("range")
        if rng is not None and isinstance(getattr(params, f.name), float):
            rng = (float(rng[0]), float(rng[1]))
        out.append(ParamSpec(f.name, getattr(params, f.name), f.metadata["description"], rng))
    return out
