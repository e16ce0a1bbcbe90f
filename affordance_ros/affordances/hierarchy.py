"""The affordance hierarchy: YAML-defined rules evaluated with subjective logic (step S4).

A hierarchy file (``config/affordances.yaml``) has four sections:

``hand``
    the embodiment (:class:`geometry.Hand`).
``properties``
    per-primitive beliefs from geometry: ``{function, certainty, params}``
    (functions: horizontal, vertical, large, immobile); a property may
    instead be a ``rule`` over other properties (e.g. movable = NOT immobile).
``pair_properties``
    beliefs over pairs of poses for bimanual affordances (function: span).
``affordances``
    each either ``elementary: <function>`` (platform_grasp, prismatic_grasp,
    spherical_grasp) with ``applies_to`` primitive kinds and ``params``, or a
    ``rule`` over affordances and properties (see :mod:`.rules`), optionally
    ``bimanual: true`` (rules over pose pairs, using ``both(...)``). Every
    entry has a ``description`` (what it means for the robot).

Evaluation, for one set of primitives:

1. the scene pose grid: every primitive sampled (spacing, K orientations),
   and bimanual pose pairs on the same primitive (:func:`sample_pairs`);
2. properties per primitive, masses (c f, c (1 - f), 1 - c);
3. elementary affordances on the poses of their primitive kinds, masses
   (f, 1 - f, 0) discounted by the visual certainty eta;
4. rules in dependency order, on the poses where they can hold (the domain:
   AND intersects operand kinds, OR unites them). An operand evaluated
   outside its own domain is certainly false there (a cylinder pose affords
   no platform grasp).

``hook(name, grid)`` is applied to each affordance as soon as it is
evaluated, before anything that depends on it: the evidence-fusion node uses
it to fuse selective observations into the joint belief, so that evidence on a
lower-level affordance reaches the higher-level ones through the same rules.

Opinions from elsewhere (joint beliefs, tests) go in through public entry
points as well: :meth:`Hierarchy.evaluate_rules` takes the elementary grids
and a :class:`PropertyTable`, and :meth:`Hierarchy.derive_properties` gives
the rule properties (movable = NOT immobile) for given masses of the
function properties.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import reduce
from typing import Callable

import numpy as np

from ..core.belief import BeliefGrid, Masses, PoseGrid
from ..core.logic import and_, not_, or_
from ..core.posegrid import DEFAULT_ORIENTATIONS, DEFAULT_SPACING, PRODUCT_KINDS, sample_blocks
from ..core.primitives import Cylinder, Plane, plane_basis
from ..paths import config_path, load_yaml
from . import geometry
from .rules import And, Both, Name, Not, Or, RuleError, has_both, names, parse, topological_order

KINDS = ("plane", "cylinder", "sphere")
KIND_CODE = {k: i for i, k in enumerate(KINDS)}

ELEMENTARY = {
    "platform_grasp": lambda prim, pos, q, hand, planes, **kw: geometry.platform_grasp(prim, pos, q, hand, **kw),
    "prismatic_grasp": geometry.prismatic_grasp,
    "spherical_grasp": geometry.spherical_grasp,
}
BATCHED = {"prismatic_grasp": geometry.prismatic_grasps, "spherical_grasp": geometry.spherical_grasps}
"""Elementary functions that take the poses of many primitives at once: ``fn(prims, counts, pos, q, ...)``."""
PERIODIC = {"platform_grasp"}
"""Elementary functions that take ``period=K`` for a primitive's whole grid of positions x K orientations."""
PROPERTIES = {"horizontal": geometry.horizontal, "vertical": geometry.vertical, "large": geometry.large,
              "immobile": geometry.immobile}
SCENE_PROPERTIES = {"immobile": geometry.immobile_all}
"""Properties that depend on the other primitives, evaluated for a whole scene at once (vectorized)."""
NEEDS_SCENE = set(SCENE_PROPERTIES)
PAIR_PROPERTIES = {"span"}


def _certain_false(n) -> Masses:
    return Masses(np.zeros(n), np.ones(n), np.zeros(n))


def _fit_masses(f, certainty: float) -> Masses:
    f = np.asarray(f, dtype=np.float64)
    return Masses(certainty * f, certainty * (1.0 - f), np.full(f.shape, 1.0 - certainty))


@dataclass
class AffordanceSpec:
    name: str
    description: str
    kinds: frozenset
    bimanual: bool = False
    elementary: str | None = None
    params: dict = field(default_factory=dict)
    rule_text: str | None = None
    rule: object = None


@dataclass
class Scene:
    """Pose grids sampled on a set of primitives."""

    primitives: list
    poses: PoseGrid                 # every unimanual pose, primitive by primitive
    kind: np.ndarray                # (N,) kind code per pose
    prim_index: np.ndarray          # (N,) index into ``primitives`` per pose
    pairs: np.ndarray               # (P, 2) indices into ``poses`` of bimanual pose pairs
    spacing: float
    orientations: int
    blocks: np.ndarray                      # (n + 1,) first pose of every primitive, then the number of poses
    _domains: dict = field(default_factory=dict, repr=False)
    _pair_kind: np.ndarray | None = field(default=None, repr=False)

    @property
    def pair_kind(self) -> np.ndarray:
        if self._pair_kind is None:
            self._pair_kind = self.kind[self.pairs[:, 0]] if len(self.pairs) else np.zeros(0, dtype=np.int8)
        return self._pair_kind

    def domain(self, kinds: frozenset, bimanual: bool):
        """(indices, PoseGrid) of the poses (or pairs) whose primitive kind is in ``kinds``, cached."""
        key = (kinds, bimanual)
        if key not in self._domains:
            of = self.pair_kind if bimanual else self.kind
            mask = np.zeros(len(of), dtype=bool)
            for k in kinds:
                mask |= of == KIND_CODE[k]
            idx = np.flatnonzero(mask)
            # Kind sets that select the same poses (no pairs on cylinders, say) share one grid.
            same = [v for (_, b), v in self._domains.items() if b == bimanual and np.array_equal(v[0], idx)]
            if same:
                self._domains[key] = same[0]
            elif bimanual:        # (all pairs, the usual case: the pairs themselves, not a copy)
                self._domains[key] = (idx, pose_rows(self.poses, self.pairs if len(idx) == len(self.pairs)
                                                     else self.pairs[idx]))
            elif len(idx) == len(self.poses):
                self._domains[key] = (idx, self.poses)
            else:       # increasing indices: consecutive if the ends are (kinds come in blocks)
                rows = slice(int(idx[0]), int(idx[-1]) + 1) if len(idx) and idx[-1] - idx[0] == len(idx) - 1 else idx
                self._domains[key] = (idx, pose_rows(self.poses, rows))
        return self._domains[key]


def pose_rows(poses: PoseGrid, rows: np.ndarray) -> PoseGrid:
    """The unimanual poses ``rows`` (N,) or a slice of a grid, or pose pairs for index pairs (N, 2).

    Equal to ``poses.subset(rows)`` (pairs: the two hands' poses side by side,
    primitive of the first), without validating again what ``poses`` already
    validated; a slice (or a run of consecutive rows) becomes views, not copies.
    """
    if poses.n_effectors != 1:
        raise ValueError("pose_rows takes rows of a unimanual grid")
    if not isinstance(rows, slice):
        rows = np.asarray(rows, dtype=np.intp)
        if rows.ndim == 1 and len(rows) and rows[-1] - rows[0] == len(rows) - 1 and np.all(np.diff(rows) == 1):
            rows = slice(int(rows[0]), int(rows[-1]) + 1)
    if isinstance(rows, slice):
        pos, q, ids = poses.positions[rows], poses.quaternions[rows], poses.primitive_ids[rows]
    elif rows.ndim == 1:           # (np.take gathers rows several times faster than fancy indexing)
        pos, q, ids = (np.take(a, rows, axis=0) for a in (poses.positions, poses.quaternions, poses.primitive_ids))
    else:
        pos = np.take(poses.positions[:, 0], rows, axis=0)         # (N, 2, 3)
        q = np.take(poses.quaternions[:, 0], rows, axis=0)
        ids = np.take(poses.primitive_ids, rows[:, 0])
    for arr in (pos, q, ids):
        arr.setflags(write=False)
    return PoseGrid(pos, q, ids)


def sample_pairs(primitives, poses: PoseGrid, prim_index: np.ndarray, k: int, spacing: float,
                 separations, position_stride: int, orientation_stride: int) -> np.ndarray:
    """Bimanual pose pairs on one primitive: two poses ``s`` apart along a surface direction, same orientation.

    For each primitive, every ``position_stride``-th sampled position is an
    anchor; its partner is the sampled position closest to anchor + s * t for
    each separation s and tangent direction t (plane: both in-plane axes;
    cylinder: the axis; spheres get no pairs), if one lies within half a
    spacing of it. Both hands take the same orientation index, every
    ``orientation_stride``-th of the K.
    """
    from scipy.spatial import cKDTree

    out = []
    counts = np.bincount(prim_index, minlength=len(primitives))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]) if len(counts) else counts
    for i, prim in enumerate(primitives):
        n_pos = counts[i] // k
        if isinstance(prim, Plane):
            dirs = list(plane_basis(prim.normal))
        elif isinstance(prim, Cylinder):
            dirs = [prim.axis / np.linalg.norm(prim.axis)]
        else:
            dirs = []
        if n_pos == 0 or not dirs:
            continue
        start = starts[i]
        pos = poses.positions[start:start + counts[i]:k, 0]
        anchors = np.arange(0, n_pos, max(1, position_stride))
        o = np.arange(0, k, max(1, orientation_stride))[:, None]               # orientation-major
        lattice = _plane_lattice(prim, pos, spacing) if isinstance(prim, Plane) else None
        tree = cKDTree(pos) if lattice is None else None
        for s in separations:
            for t in dirs:
                if lattice is None:
                    dist, j = tree.query(pos[anchors] + s * t)
                    ok = dist < spacing / 2
                else:
                    j, ok = lattice(anchors, s * t)
                out.append(np.stack([(start + anchors[ok] * k + o).ravel(), (start + j[ok] * k + o).ravel()], axis=1))
    if not out:
        return np.zeros((0, 2), dtype=np.intp)
    return np.concatenate(out).astype(np.intp)


def _plane_lattice(plane: Plane, pos: np.ndarray, spacing: float):
    """For positions on a plane's sampling lattice (as :func:`posegrid.sample_plane` lays it out), a lookup
    ``(anchors, shift) -> (nearest position to pos[anchors] + shift, whether it lies within spacing / 2)``
    by integer lattice coordinates: what a k-d tree query answers, without the tree. None when the
    positions are not on the lattice.
    """
    n = plane.normal / np.linalg.norm(plane.normal)
    anchor = -plane.offset * n
    u, v = plane_basis(n)
    rel = pos - anchor
    ij = np.rint(np.stack([rel @ u, rel @ v], axis=1) / spacing).astype(np.int64)
    if len(pos) == 0 or not np.abs(anchor + ij[:, :1] * spacing * u + ij[:, 1:] * spacing * v - pos).max() \
            <= 1e-6 * spacing:         # (NaN compares False: not on the lattice)
        return None
    lo = ij.min(axis=0)
    size = ij.max(axis=0) - lo + 1
    table = np.full(int(size[0]) * int(size[1]), -1, dtype=np.intp)
    table[(ij[:, 0] - lo[0]) * size[1] + (ij[:, 1] - lo[1])] = np.arange(len(pos))

    def lookup(anchors, shift):
        step = np.array([shift @ u, shift @ v]) / spacing          # the shift in lattice steps
        d = np.rint(step)
        # The nearest lattice point to a shifted position is d steps away; no other one comes within half a
        # spacing, so the neighbour exists iff that lattice point was sampled (and the rest is near enough).
        near = np.linalg.norm((step - d) * spacing) < spacing / 2 and abs(shift @ n) < spacing / 2
        target = ij[anchors] + d.astype(np.int64) - lo
        inside = np.all((target >= 0) & (target < size), axis=1) & near
        j = np.full(len(anchors), -1, dtype=np.intp)
        j[inside] = table[target[inside, 0] * size[1] + target[inside, 1]]
        return np.where(j >= 0, j, 0), j >= 0

    return lookup


def _by_primitive(prim_index: np.ndarray, idx: np.ndarray):
    """``(primitive, selection, scene rows)`` for each primitive among the rows ``idx`` of a scene.

    Scenes hold each primitive's poses in one block, so selections and rows
    are slices where they can be (views instead of copies of the poses).
    """
    if len(prim_index) == 0:
        return
    if np.all(prim_index[1:] >= prim_index[:-1]):
        cut = np.flatnonzero(prim_index[1:] != prim_index[:-1]) + 1
        for a, b in zip(np.concatenate([[0], cut]).tolist(), np.concatenate([cut, [len(prim_index)]]).tolist()):
            rows = idx[a:b]
            if np.all(np.diff(rows) == 1):
                rows = slice(int(rows[0]), int(rows[-1]) + 1)
            yield int(prim_index[a]), slice(a, b), rows
        return
    for i in np.unique(prim_index):
        sel = prim_index == i
        yield int(i), sel, idx[sel]


class Hierarchy:
    """A loaded, checked hierarchy definition."""

    def __init__(self, spec: dict, source: str = "<dict>"):
        self.source = source
        for key in spec:
            if key not in ("hand", "properties", "pair_properties", "affordances", "sampling"):
                raise RuleError(f"{source}: unknown section {key!r}")
        self.hand = geometry.Hand.from_dict(spec.get("hand", {}))
        self.sampling = dict(spec.get("sampling", {}))
        self.properties = self._load_properties(spec.get("properties", {}))
        self.pair_properties = dict(spec.get("pair_properties", {}))
        for name, p in self.pair_properties.items():
            if p.get("function") not in PAIR_PROPERTIES:
                raise RuleError(f"{source}: pair property {name!r} needs function in {sorted(PAIR_PROPERTIES)}")
        self.affordances = self._load_affordances(spec.get("affordances", {}))
        deps = {n: (names(a.rule) & set(self.affordances)) if a.rule is not None else set()
                for n, a in self.affordances.items()}
        self.order = topological_order(deps)
        self._resolve_kinds()

    @classmethod
    def from_yaml(cls, path=None) -> "Hierarchy":
        path = path or config_path("affordances.yaml")
        return cls(load_yaml(path), source=str(path))

    # -- loading ----------------------------------------------------------------------
    def _load_properties(self, props: dict) -> dict:
        out = {}
        for name, p in props.items():
            if "rule" in p:
                out[name] = {"rule": parse(p["rule"]), "description": p.get("description", "")}
            elif p.get("function") in PROPERTIES:
                c = float(p.get("certainty", 1.0))
                if not 0.0 <= c <= 1.0:
                    raise RuleError(f"{self.source}: property {name!r}: certainty must lie in [0, 1]")
                out[name] = {"function": p["function"], "certainty": c, "params": dict(p.get("params", {})),
                             "description": p.get("description", "")}
            else:
                raise RuleError(f"{self.source}: property {name!r} needs a rule or a function in {sorted(PROPERTIES)}")
        for name, p in out.items():
            if "rule" in p:
                unknown = names(p["rule"]) - set(out)
                if unknown:
                    raise RuleError(f"{self.source}: property {name!r} refers to unknown {sorted(unknown)}")
        topological_order({n: names(p["rule"]) if "rule" in p else set() for n, p in out.items()})
        return out

    def _load_affordances(self, affs: dict) -> dict:
        out = {}
        for name, a in affs.items():
            if not name.replace("_", "").isalnum() or name != name.lower():
                raise RuleError(f"{self.source}: affordance name {name!r} must be snake_case")
            bimanual = bool(a.get("bimanual", False))
            if "elementary" in a:
                fn = a["elementary"]
                if fn not in ELEMENTARY:
                    raise RuleError(f"{self.source}: {name}: unknown elementary function {fn!r}")
                kinds = frozenset(a.get("applies_to", []))
                if not kinds or not kinds <= set(KINDS):
                    raise RuleError(f"{self.source}: {name}: applies_to must list kinds from {KINDS}")
                if bimanual:
                    raise RuleError(f"{self.source}: {name}: elementary affordances are unimanual")
                out[name] = AffordanceSpec(name, a.get("description", ""), kinds, False, fn, dict(a.get("params", {})))
            elif "rule" in a:
                out[name] = AffordanceSpec(name, a.get("description", ""), frozenset(), bimanual,
                                           rule_text=a["rule"], rule=parse(a["rule"]))
            else:
                raise RuleError(f"{self.source}: affordance {name!r} needs 'elementary' or 'rule'")
        known = set(out) | set(self.properties) | set(self.pair_properties)
        for a in out.values():
            if a.rule is None:
                continue
            unknown = names(a.rule) - known
            if unknown:
                raise RuleError(f"{self.source}: {a.name}: rule refers to unknown {sorted(unknown)}")
            if a.bimanual:
                self._check_bimanual(a.name, a.rule, inside_both=False, affs=out)
            else:
                if has_both(a.rule):
                    raise RuleError(f"{self.source}: {a.name}: both(...) needs bimanual: true")
                bad = names(a.rule) & set(self.pair_properties)
                if bad:
                    raise RuleError(f"{self.source}: {a.name}: pair properties {sorted(bad)} need bimanual: true")
                bad = [n for n in names(a.rule) if n in out and out[n].bimanual]
                if bad:
                    raise RuleError(f"{self.source}: {a.name}: unimanual rule uses bimanual {bad}")
        return out

    def _check_bimanual(self, name, node, inside_both, affs):
        if isinstance(node, Name):
            if node.name in affs and not affs[node.name].bimanual and not inside_both:
                raise RuleError(f"{self.source}: {name}: unimanual {node.name!r} must appear inside both(...)")
            if inside_both and (node.name in self.pair_properties or (node.name in affs and affs[node.name].bimanual)):
                raise RuleError(f"{self.source}: {name}: {node.name!r} is not unimanual, cannot be inside both(...)")
        elif isinstance(node, Both):
            self._check_bimanual(name, node.operand, True, affs)
        elif isinstance(node, Not):
            self._check_bimanual(name, node.operand, inside_both, affs)
        else:
            self._check_bimanual(name, node.left, inside_both, affs)
            self._check_bimanual(name, node.right, inside_both, affs)

    def _resolve_kinds(self):
        all_kinds = frozenset(KINDS)

        def kinds_of(node):
            if isinstance(node, Name):
                a = self.affordances.get(node.name)
                return a.kinds if a is not None else all_kinds
            if isinstance(node, Not):
                return all_kinds
            if isinstance(node, Both):
                return kinds_of(node.operand)
            if isinstance(node, And):
                return kinds_of(node.left) & kinds_of(node.right)
            return kinds_of(node.left) | kinds_of(node.right)

        for n in self.order:
            a = self.affordances[n]
            if a.rule is not None:
                a.kinds = kinds_of(a.rule)
                if not a.kinds:
                    raise RuleError(f"{self.source}: {n}: rule {a.rule_text!r} can hold on no primitive kind")

    @property
    def names(self) -> list[str]:
        return list(self.order)

    # -- sampling ---------------------------------------------------------------------
    def sample(self, primitives, spacing: float | None = None, orientations: int | None = None) -> Scene:
        spacing = float(spacing or self.sampling.get("spacing", DEFAULT_SPACING))
        k = int(orientations or self.sampling.get("orientations", DEFAULT_ORIENTATIONS))
        prims = list(primitives)
        poses, counts = sample_blocks(prims, spacing, k)
        prim_index = np.repeat(np.arange(len(prims)), counts).astype(np.intp)
        kind = np.repeat(np.array([KIND_CODE[p.kind] for p in prims], dtype=np.int8), counts)
        bi = self.sampling.get("bimanual", {})
        pairs = sample_pairs(prims, poses, prim_index, k, spacing,
                             separations=bi.get("separations", [0.3, 0.45]),
                             position_stride=int(bi.get("position_stride", 2)),
                             orientation_stride=int(bi.get("orientation_stride", 2))) \
            if any(a.bimanual for a in self.affordances.values()) else np.zeros((0, 2), dtype=np.intp)
        pairs.setflags(write=False)       # shared as the scene indices of bimanual grids
        return Scene(prims, poses, kind, prim_index, pairs, spacing, k, np.concatenate([[0], np.cumsum(counts)]))

    # -- evaluation -------------------------------------------------------------------
    def property_masses(self, primitives) -> dict[str, Masses]:
        """Per-primitive masses of every property, arrays aligned with ``primitives``."""
        out: dict[str, Masses] = {}
        n = len(primitives)
        for name, p in self.properties.items():
            if "rule" in p:
                continue
            fn = PROPERTIES[p["function"]]
            if p["function"] in SCENE_PROPERTIES:
                f = SCENE_PROPERTIES[p["function"]](primitives, **p["params"])
            else:
                f = [fn(prim, **p["params"]) for prim in primitives]
            out[name] = _fit_masses(np.array(f, dtype=np.float64).reshape(n), p["certainty"])
        return self.derive_properties(out)

    def derive_properties(self, base: dict[str, Masses]) -> dict[str, Masses]:
        """Every property's per-primitive masses from given masses of the function properties.

        ``base`` maps each property defined by a ``function`` to its masses
        (arrays aligned with some list of primitives); the properties defined
        by a ``rule`` (movable = NOT immobile) are evaluated on them in
        dependency order. :meth:`property_masses` is this on the geometric
        fits; callers (tests, other evidence sources) may give their own
        opinions and pass the result to :class:`PropertyTable`.
        """
        missing = [k for k, p in self.properties.items() if "rule" not in p and k not in base]
        if missing:
            raise KeyError(f"derive_properties: no masses for {missing}")
        out = {k: base[k] for k, p in self.properties.items() if "rule" not in p}
        order = topological_order({k: names(p["rule"]) if "rule" in p else set() for k, p in self.properties.items()})
        for name in order:
            p = self.properties[name]
            if "rule" in p:
                out[name] = self._eval_static(p["rule"], out)
        return out

    def _eval_static(self, node, values):
        if isinstance(node, Name):
            return values[node.name]
        if isinstance(node, Not):
            return not_(self._eval_static(node.operand, values))
        op = and_ if isinstance(node, And) else or_
        return op(self._eval_static(node.left, values), self._eval_static(node.right, values))

    def layout(self, scene: Scene, names_: set | None = None) -> dict[str, "Placed"]:
        """Where each affordance lives in ``scene``: its pose grid and scene indices (pose pairs for bimanual)."""
        out, pair_rows = {}, {}
        for name in self.order:
            if names_ is not None and name not in names_:
                continue
            a = self.affordances[name]
            idx, grid = scene.domain(a.kinds, a.bimanual)
            if a.bimanual:       # affordances sharing a domain share its arrays (see _Target.memo)
                if id(idx) not in pair_rows:
                    pair_rows[id(idx)] = scene.pairs if len(idx) == len(scene.pairs) else scene.pairs[idx]
                idx = pair_rows[id(idx)]
            out[name] = Placed(grid, idx)
        return out

    def elementary_grid(self, name: str, scene: Scene, placed: "Placed", eta: float) -> BeliefGrid:
        """Visual evidence of an elementary affordance: geometric fit discounted by ``eta``."""
        a = self.affordances[name]
        planes = [p for p in scene.primitives if isinstance(p, Plane)]
        idx = placed.scene_index
        f = np.zeros(len(idx))
        segments = list(_by_primitive(scene.prim_index[idx], idx))
        if a.elementary in BATCHED and segments:
            # All primitives in one call, their poses primitive by primitive (as scenes hold them already).
            parts = [np.arange(len(idx))[sel] for _, sel, _ in segments]
            order = np.concatenate(parts)
            rows = idx[order]
            if len(rows) and rows[-1] - rows[0] == len(rows) - 1 and np.all(np.diff(rows) == 1):
                rows = slice(int(rows[0]), int(rows[-1]) + 1)
            f[order] = BATCHED[a.elementary]([scene.primitives[i] for i, _, _ in segments], [len(x) for x in parts],
                                             scene.poses.positions[rows, 0], scene.poses.quaternions[rows, 0],
                                             self.hand, planes, **a.params)
        else:
            fn = ELEMENTARY[a.elementary]
            for i, sel, rows in segments:
                prim = scene.primitives[i]
                kw = dict(a.params)
                if a.elementary in PERIODIC and self._whole_product(scene, i, rows):
                    kw["period"] = scene.orientations
                f[sel] = fn(prim, scene.poses.positions[rows, 0], scene.poses.quaternions[rows, 0], self.hand, planes, **kw)
        # discount(_fit_masses(f, 1.0), eta) without the intermediate arrays: the same operations.
        if not 0.0 <= eta <= 1.0:
            raise ValueError("eta must lie in [0, 1]")
        b = f * eta
        d = np.subtract(1.0, f, out=f)
        d *= eta
        u = 1.0 - b
        u -= d
        return BeliefGrid(placed.poses, b, d, u, validate=False)

    @staticmethod
    def _whole_product(scene: Scene, i: int, rows) -> bool:
        """True when ``rows`` are all of primitive i's poses and its sampler made positions x K orientations."""
        return isinstance(rows, slice) and scene.primitives[i].kind in PRODUCT_KINDS \
            and rows.start == scene.blocks[i] and rows.stop == scene.blocks[i + 1] and rows.step in (None, 1)

    def evaluate(self, scene: Scene, eta: float = 0.5, hook: Callable | None = None,
                 only: set | None = None) -> dict[str, BeliefGrid]:
        """Visual belief grids of every affordance (or of ``only`` and what they need)."""
        if not 0.0 <= eta <= 1.0:
            raise ValueError("eta must lie in [0, 1]")
        wanted = self.closure(only) if only else set(self.order)
        layout = self.layout(scene, wanted)
        elementary = {n: self.elementary_grid(n, scene, layout[n], eta)
                      for n in layout if self.affordances[n].elementary is not None}
        props = PropertyTable(self.property_masses(scene.primitives), [p.id for p in scene.primitives])
        return self.evaluate_rules(layout, elementary, props, hook)

    def evaluate_rules(self, layout: dict[str, "Placed"], elementary: dict[str, BeliefGrid],
                       props: "PropertyTable", hook: Callable | None = None) -> dict[str, BeliefGrid]:
        """Derived affordances from given elementary grids, in dependency order.

        ``layout`` places every affordance (pose grid + scene indices);
        ``elementary`` holds the grids of the elementary ones (visual evidence,
        or joint beliefs); ``hook(name, grid)`` may replace each result before
        anything that depends on it is evaluated.
        """
        results: dict[str, BeliefGrid] = {}
        maps: dict[str, IndexMap] = {}
        memo: dict = {}      # operands and properties gathered at a domain, shared by the rules on it
        for name in self.order:
            if name not in layout:
                continue
            a = self.affordances[name]
            placed = layout[name]
            if a.elementary is not None:
                g = elementary[name]
            else:
                missing = [n for n in names(a.rule) if n in self.affordances and n not in results]
                if missing:
                    raise KeyError(f"{name}: operands {missing} were not evaluated")
                m = self._eval(a.rule, _Target(placed, props, None, memo=memo), results, layout, maps)
                if _bare(a.rule):    # the masses of an operand itself (maybe memoized): the grid gets its own
                    m = Masses(*(x.copy() for x in m))
                g = BeliefGrid(placed.poses, *m, validate=False)
            if hook is not None:
                g = hook(name, g)
            results[name] = g
        return results

    def rule_masses(self, name: str, placed: "Placed", operands: dict, layout: dict, props: "PropertyTable",
                    maps: dict | None = None) -> Masses:
        """Evaluate one derived affordance's rule at the poses of ``placed`` (all of its grid or some rows)."""
        a = self.affordances[name]
        if a.rule is None:
            raise KeyError(f"{name} is elementary and has no rule")
        return self._eval(a.rule, _Target(placed, props, None), operands, layout, {} if maps is None else maps)

    def dependents(self, name: str) -> list[str]:
        """Affordances whose rules use ``name`` directly or indirectly, in evaluation order."""
        hit = {name}
        out = []
        for n in self.order:
            a = self.affordances[n]
            if a.rule is not None and names(a.rule) & hit:
                hit.add(n)
                out.append(n)
        return out

    def closure(self, only) -> set:
        """The named affordances and everything their rules need."""
        need, stack = set(), list(only)
        while stack:
            n = stack.pop()
            if n in need:
                continue
            if n not in self.affordances:
                raise KeyError(f"unknown affordance {n!r}")
            need.add(n)
            a = self.affordances[n]
            if a.rule is not None:
                stack.extend(x for x in names(a.rule) if x in self.affordances)
        return need

    def _eval(self, node, t: "_Target", results, layout, maps) -> Masses:
        if isinstance(node, Name):
            n = node.name
            if n in self.pair_properties:
                return t.pair_property(self.pair_properties[n])
            if n in t.props.masses:
                return t.property(n)
            return t.gather(results[n], self._index_map(n, layout, maps))
        if isinstance(node, Not):
            return not_(self._eval(node.operand, t, results, layout, maps))
        if isinstance(node, Both):
            left = self._eval(node.operand, t.hand(0), results, layout, maps)
            right = self._eval(node.operand, t.hand(1), results, layout, maps)
            return and_(left, right)
        op = and_ if isinstance(node, And) else or_
        operands = _chain(node, type(node))
        if isinstance(node, Or):
            m = self._or_of_parts(operands, t, results, layout, maps)
            if m is not None:
                return m
        local = [self._per_primitive(o, t.props) for o in operands]
        if any(local) and not all(local):
            # AND and OR are associative and commutative (Eq. 11): combine the per-primitive properties of
            # the chain per primitive (a few values), then with the rest of the chain one primitive's block
            # of poses at a time, instead of one pose-sized operation per property (support = g_platform
            # AND horizontal AND immobile) and a pose-sized copy of each property.
            mine = tuple(o for o, is_local in zip(operands, local) if is_local)
            per = reduce(op, (self._eval_primitives(o, t.props) for o in mine))
            rest = [self._eval(o, t, results, layout, maps) for o, is_local in zip(operands, local) if not is_local]
            return t.combine(op, reduce(op, rest), (type(node).__name__, mine), per)
        return op(self._eval(node.left, t, results, layout, maps), self._eval(node.right, t, results, layout, maps))

    def _index_map(self, n: str, layout, maps) -> "IndexMap":
        if n not in maps:
            idx = layout[n].scene_index      # affordances on one domain share its map
            maps[n] = next((m for m in maps.values() if m.source is idx), None) or IndexMap(idx)
        return maps[n]

    def _or_of_parts(self, operands, t: "_Target", results, layout, maps) -> Masses | None:
        """An OR chain of affordances that each cover one run of the target's poses (or none), else None.

        An operand is certainly false (0, 1, 0) where it has no poses, and
        OR with (0, 1, 0) keeps (b, d) exactly (b + 0 - b 0 = b, d 1 = d): for
        operands on disjoint runs (g_prismatic OR g_platform on the cylinders'
        and the planes' poses) the chain is their masses side by side, and
        operands without poses at the target drop out. The numbers are those
        of or_ applied left to right.
        """
        if not all(isinstance(o, Name) and o.name in self.affordances and o.name in results for o in operands):
            return None
        parts = [t.part(results[o.name], self._index_map(o.name, layout, maps)) for o in operands]
        whole = [o for o, p in zip(operands, parts) if p is None]
        runs = sorted(((p, results[o.name]) for o, p in zip(operands, parts) if p is not None and p[0] < p[1]),
                      key=lambda r: r[0])
        if whole and not runs and len(whole) < len(operands):
            m = reduce(or_, [self._eval(o, t, results, layout, maps) for o in whole])
            if len(whole) == 1:       # or_ with a certainly false operand: new arrays, u recomputed
                m = Masses(m.belief.copy(), m.disbelief.copy(), np.empty(len(m.belief)))
                _remainder_into(*m)
            return m
        if whole or any(a[0][1] > b[0][0] for a, b in zip(runs, runs[1:])):
            return None              # overlapping operands: the general path
        n = len(t.scene_index)
        b, d = np.zeros(n), np.ones(n)
        for (lo, hi, src), grid in runs:
            b[lo:hi] = grid.belief[src:src + hi - lo]
            d[lo:hi] = grid.disbelief[src:src + hi - lo]
        m = Masses(b, d, np.empty(n))
        _remainder_into(*m)
        return m

    def _per_primitive(self, node, props: "PropertyTable") -> bool:
        """True for an expression of per-primitive properties only (the same at every pose of a primitive)."""
        if isinstance(node, Name):
            return node.name in props.masses and node.name not in self.pair_properties
        if isinstance(node, Not):
            return self._per_primitive(node.operand, props)
        if isinstance(node, (And, Or)):
            return self._per_primitive(node.left, props) and self._per_primitive(node.right, props)
        return False

    def _eval_primitives(self, node, props: "PropertyTable") -> Masses:
        """A per-primitive expression on the property table's masses (one value per primitive)."""
        if isinstance(node, Name):
            return props.masses[node.name]
        if isinstance(node, Not):
            return not_(self._eval_primitives(node.operand, props))
        op = and_ if isinstance(node, And) else or_
        return op(self._eval_primitives(node.left, props), self._eval_primitives(node.right, props))


def _remainder_into(b, d, u):
    """u = max(1 - b - d, 0) into u, as :func:`core.logic._remainder` computes it."""
    np.subtract(1.0, b, out=u)
    np.subtract(u, d, out=u)
    np.maximum(u, 0.0, out=u)


def _and_into(b1, d1, b2, d2, b, d, u):
    """:func:`and_` written into (b, d, u): the same operations (d = (d1 + d2) - d1 d2)."""
    np.multiply(b1, b2, out=b)
    np.add(d1, d2, out=u)
    np.multiply(d1, d2, out=d)
    np.subtract(u, d, out=d)
    _remainder_into(b, d, u)


def _or_into(b1, d1, b2, d2, b, d, u):
    """:func:`or_` written into (b, d, u): b = (b1 + b2) - b1 b2, d = d1 d2."""
    np.add(b1, b2, out=u)
    np.multiply(b1, b2, out=b)
    np.subtract(u, b, out=b)
    np.multiply(d1, d2, out=d)
    _remainder_into(b, d, u)


_INTO = {and_: _and_into, or_: _or_into}
CHUNK = 8192
"""Rows per piece where a computation over pose pairs runs in cache-sized pieces."""


def _chain(node, kind) -> list:
    """The operands of a chain of one binary operator, left to right: a AND b AND c -> [a, b, c]."""
    if isinstance(node, kind):
        return _chain(node.left, kind) + _chain(node.right, kind)
    return [node]


def _consecutive_start(idx: np.ndarray) -> int | None:
    """The first of a 1-D array of consecutive integers (i, i + 1, ...), else None."""
    if idx.ndim != 1 or len(idx) == 0 or idx[-1] - idx[0] != len(idx) - 1 or not np.all(np.diff(idx) == 1):
        return None
    return int(idx[0])


def _runs(values: np.ndarray):
    """(first index, length) of every run of equal consecutive values of a 1-D array."""
    first = np.flatnonzero(np.concatenate([[True], values[1:] != values[:-1]])) if len(values) else \
        np.zeros(0, dtype=np.intp)
    return first, np.diff(np.append(first, len(values)))


def _bare(node) -> bool:
    """True for a rule that is a name, or NOT of one: its masses are an operand's arrays, not new ones."""
    while isinstance(node, Not):
        node = node.operand
    return isinstance(node, Name)


@dataclass
class Placed:
    """An affordance's pose grid and the scene indices of its poses: (N,) or, for pose pairs, (N, 2)."""

    poses: PoseGrid
    scene_index: np.ndarray

    def subset(self, rows: np.ndarray) -> "Placed":
        return Placed(self.poses.subset(rows), self.scene_index[rows])


class IndexMap:
    """Rows of a grid by scene index (or index pair): lookup returns -1 where absent.

    Single indices use a dense inverse table (O(1) per lookup), or just an
    offset when they are one run of consecutive indices (the poses of a
    primitive kind usually are); index pairs use sorted keys and binary search.
    """

    def __init__(self, scene_index: np.ndarray):
        idx = np.asarray(scene_index, dtype=np.int64)
        self.source = scene_index
        self.n = len(idx)
        self.start = None
        self.single = idx.ndim == 1
        self.dense = None
        if idx.ndim == 1:
            if len(idx) and idx[-1] - idx[0] == len(idx) - 1 and np.all(np.diff(idx) == 1):
                self.start = int(idx[0])          # row = scene index - start
            else:
                self.dense = np.full(int(idx.max()) + 1 if len(idx) else 0, -1, dtype=np.intp)
                self.dense[idx] = np.arange(len(idx))
        else:
            keys = self._keys(idx)
            self.order = np.argsort(keys, kind="stable")
            self.sorted = keys[self.order]

    @staticmethod
    def _keys(idx: np.ndarray) -> np.ndarray:
        return idx[:, 0] * (1 << 31) + idx[:, 1]

    def lookup(self, scene_index: np.ndarray) -> np.ndarray:
        q = np.asarray(scene_index, dtype=np.int64)
        if self.single:
            if q.ndim != 1:
                raise ValueError("a map of single indices cannot look up index pairs")
            if self.start is not None:
                row = q - self.start
                if len(q) and row.min() >= 0 and row.max() < self.n:
                    return row
                return np.where((row >= 0) & (row < self.n), row, -1)
            if len(q) and len(self.dense) and q.min() >= 0 and q.max() < len(self.dense):
                return np.take(self.dense, q)
            ok = (q >= 0) & (q < len(self.dense))
            return np.where(ok, self.dense[np.where(ok, q, 0)] if len(self.dense) else -1, -1)
        keys = self._keys(q)
        if len(self.sorted) == 0:
            return np.full(len(keys), -1, dtype=np.intp)
        pos = np.clip(np.searchsorted(self.sorted, keys), 0, len(self.sorted) - 1)
        return np.where(self.sorted[pos] == keys, self.order[pos], -1)


@dataclass
class PropertyTable:
    """Per-primitive property masses, aligned with ``ids``."""

    masses: dict
    ids: list

    def rows(self, primitive_ids: np.ndarray) -> np.ndarray:
        ids = np.asarray(self.ids, dtype=np.int64)
        if ids.size == 0:
            return np.full(len(primitive_ids), -1, dtype=np.intp)
        return IndexMap(ids).lookup(primitive_ids)


class _Target:
    """Where a rule is evaluated: the poses of one affordance (one hand of a pair inside both())."""

    def __init__(self, placed: Placed, props: PropertyTable, hand: int | None, _rows=None, memo: dict | None = None):
        self.placed, self.props, self.which = placed, props, hand
        self._rows = _rows
        # Results by (what, operand, the array it was computed for), kept with that array so that a
        # recycled id() cannot match: rules on one domain (support, lean, push on the planes' poses)
        # need the same operands and properties. Only valid while the operands do not change, i.e.
        # within one evaluate_rules.
        self.memo = {} if memo is None else memo

    def hand(self, i: int) -> "_Target":
        return _Target(self.placed, self.props, i, self._rows, self.memo)

    def _recall(self, key, source, compute):
        hit = self.memo.get((key, id(source)))
        if hit is None or hit[0] is not source:
            hit = (source, compute())
            self.memo[(key, id(source))] = hit
        return hit[1]

    @property
    def scene_index(self) -> np.ndarray:
        idx = self.placed.scene_index
        if idx.ndim == 1 or self.which is None:
            return idx
        return idx[:, self.which]

    def property(self, name, masses: Masses | None = None) -> Masses:
        """A per-primitive property at these poses; ``masses``: per-primitive masses given by the caller
        (a combination of properties, ``name`` its key) instead of the table's."""
        ids = self.placed.poses.primitive_ids
        if self._rows is None:
            self._rows = self._recall(("rows",), ids, lambda: self.props.rows(ids))
        m = self.props.masses[name] if masses is None else masses
        return self._recall(("property", name), ids, lambda: self._property(m))

    def combine(self, op, head: Masses, key, per: Masses) -> Masses:
        """``op(head, per-primitive masses per at these poses)``, written block by block (one primitive's
        poses share its values) without expanding ``per`` to the poses; ``key`` names ``per`` for the
        expanded fallback (poses not in blocks, or an operator without a block kernel)."""
        ids = self.placed.poses.primitive_ids
        if self._rows is None:
            self._rows = self._recall(("rows",), ids, lambda: self.props.rows(ids))
        kernel = _INTO.get(op)
        n = len(self._rows)
        if kernel is None or np.shape(head.belief) != (n,) or not (n == 0 or self._rows.min() >= 0):
            return op(head, self.property(key, masses=per))
        first, length = self._recall(("runs",), self._rows, lambda: _runs(self._rows))
        if len(first) > 64:
            return op(head, self.property(key, masses=per))
        out = Masses(np.empty(n), np.empty(n), np.empty(n))
        pb, pd = per.belief.tolist(), per.disbelief.tolist()
        for a, m, row in zip(first.tolist(), length.tolist(), self._rows[first].tolist()):
            s = slice(a, a + m)
            kernel(head.belief[s], head.disbelief[s], pb[row], pd[row], out.belief[s], out.disbelief[s],
                   out.uncertainty[s])
        return out

    def _property(self, m: Masses) -> Masses:
        ok = self._rows >= 0
        if len(ok) == 0 or ok.all():
            first, length = self._recall(("runs",), self._rows, lambda: _runs(self._rows))
            if len(first) > 64:
                return Masses(*(np.take(x, self._rows) for x in m))
            # Poses come in blocks per primitive: fill each block with its primitive's value.
            out = Masses(*(np.empty(len(ok)) for _ in m))
            for a, n, row in zip(first.tolist(), length.tolist(), self._rows[first].tolist()):
                for o, x in zip(out, m):
                    o[a:a + n] = x[row]
            return out
        r = np.where(ok, self._rows, 0)
        return Masses(np.where(ok, m.belief[r], 0.0), np.where(ok, m.disbelief[r], 0.0),
                      np.where(ok, m.uncertainty[r], 1.0))

    def gather(self, grid: BeliefGrid, index_map: IndexMap) -> Masses:
        """An operand's masses at this target's poses; certainly false where the operand has no pose."""
        mine = self.scene_index
        if mine is index_map.source or (len(mine) == index_map.n and np.array_equal(mine, index_map.source)):
            return grid.masses       # same poses in the same order
        return self._recall(("gather", id(grid), id(index_map), self.which), self.placed.scene_index,
                            lambda: self._gather(grid, index_map, mine))

    def part(self, grid: BeliefGrid, index_map: IndexMap) -> tuple | None:
        """``(lo, hi, src)`` when the operand's only poses here are rows lo:hi (its rows src:src + hi - lo),
        (0, 0, 0) when it has none here, None when neither is known cheaply (or it covers these poses)."""
        mine = self.scene_index
        if index_map.start is None or mine is index_map.source or len(grid) != index_map.n:
            return None
        lo_map, hi_map = index_map.start, index_map.start + index_map.n
        start = self._recall(("start", self.which), self.placed.scene_index, lambda: _consecutive_start(mine))
        if start is not None:
            lo, hi = max(start, lo_map), min(start + len(mine), hi_map)
            if lo >= hi:
                return 0, 0, 0
            if lo == start and hi == start + len(mine) and len(mine) == index_map.n:
                return None          # the same poses
            return lo - start, hi - start, lo - lo_map
        if len(mine) == 0:
            return 0, 0, 0
        first, last = self._recall(("range", self.which), self.placed.scene_index,
                                   lambda: (int(mine.min()), int(mine.max())))
        return (0, 0, 0) if last < lo_map or first >= hi_map else None

    def _gather(self, grid: BeliefGrid, index_map: IndexMap, mine: np.ndarray) -> Masses:
        start = self._recall(("start", self.which), self.placed.scene_index, lambda: _consecutive_start(mine))
        if start is not None and index_map.start is not None and len(grid):
            # Both are runs of consecutive scene indices (say, plane and cylinder poses for lift, and
            # cylinder poses for g_prismatic): the operand covers one slice of this target.
            lo, hi = max(start, index_map.start), min(start + len(mine), index_map.start + index_map.n)
            out = _certain_false(len(mine))
            if lo < hi:
                for o, x in zip(out, grid.masses):
                    o[lo - start:hi - start] = x[lo - index_map.start:hi - index_map.start]
            return out
        src = index_map.lookup(mine)
        ok = src >= 0
        if len(grid) == 0:
            return _certain_false(len(src))
        if len(ok) == 0 or ok.all():
            return Masses(np.take(grid.belief, src), np.take(grid.disbelief, src), np.take(grid.uncertainty, src))
        # Certainly false, then the operand's masses where it has poses (often one block of rows).
        out = _certain_false(len(src))
        hit = np.flatnonzero(ok)
        if len(hit) == 0:
            return out
        rows = src[hit]
        if hit[-1] - hit[0] == len(hit) - 1 and np.all(np.diff(rows) == 1):
            hit, rows = slice(int(hit[0]), int(hit[-1]) + 1), slice(int(rows[0]), int(rows[-1]) + 1)
        for o, x in zip(out, grid.masses):
            o[hit] = x[rows]
        return out

    def pair_property(self, spec: dict) -> Masses:
        return self._recall(("pair", id(spec)), self.placed.poses, lambda: self._pair_property(spec))

    def _pair_property(self, spec: dict) -> Masses:
        # Separations from the poses as belief grids carry them (float32, msg_defs/belief_grid.yaml), so the
        # fusion node, which re-derives rules from received grids, gets bit-identical values.
        pos = self.placed.poses.positions
        sep = np.empty(len(pos))
        for a in range(0, len(pos), CHUNK):       # in pieces that stay in the CPU cache (the same operations)
            p = pos[a:a + CHUNK]
            diff = p[:, 0].astype(np.float32).astype(np.float64)
            diff -= p[:, 1].astype(np.float32)         # float32 -> float64 is exact: the same difference
            diff *= diff
            np.sqrt((diff[:, 0] + diff[:, 1]) + diff[:, 2], out=sep[a:a + CHUNK])   # np.linalg.norm's order
        params = spec.get("params", {})
        lo, hi, w = float(params.get("min", 0.2)), float(params.get("max", 0.6)), float(params.get("width", 0.02))
        f = geometry.smooth_step(sep, lo, w) * geometry.smooth_step(-sep, -hi, w)
        return _fit_masses(f, float(spec.get("certainty", 1.0)))
