"""
The affordance hierarchy: YAML-defined rules evaluated with subjective logic (step S4).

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

Modules: :mod:`.schema` (the file's sections and checks), :mod:`.sampling`
(step 1), :mod:`.index` (placement and index maps, shared with the evidence
state), :mod:`.target` (gathering operands at a rule's poses); this module
holds :class:`Hierarchy`, which loads a file and evaluates it.

Opinions from elsewhere (joint beliefs, tests) go in through public entry
points as well: :meth:`Hierarchy.evaluate_rules` takes the elementary grids
and a :class:`PropertyTable`, and :meth:`Hierarchy.derive_properties` gives
the rule properties (movable = NOT immobile) for given masses of the
function properties.
"""

from __future__ import annotations

from functools import reduce
from typing import Callable

import numpy as np

from ..core.belief import BeliefGrid, Masses
from ..core.logic import and_, not_, or_, remainder_into
from ..core.posegrid import DEFAULT_ORIENTATIONS, DEFAULT_SPACING, PRODUCT_KINDS
from ..core.primitives import Plane
from ..paths import config_path, load_yaml
from . import geometry
from .index import IndexMap, Placed, PropertyTable, as_slice
from .rules import And, Both, Name, Not, Or, RuleError, names, topological_order
from .sampling import Scene, by_primitive, pose_rows, sample_pairs, sample_scene
from .schema import (
    BATCHED,
    ELEMENTARY,
    PAIR_PROPERTIES,
    PERIODIC,
    PROPERTIES,
    SCENE_PROPERTIES,
    SECTIONS,
    load_affordances,
    load_properties,
    resolve_kinds,
)
from .target import Target, fit_masses

__all__ = [
    "Hierarchy",
    "IndexMap",
    "Placed",
    "PropertyTable",
    "Scene",
    "pose_rows",
    "sample_pairs",
]


class Hierarchy:
    """A loaded, checked hierarchy definition."""

    def __init__(self, spec: dict, source: str = "<dict>"):
        self.source = source
        for key in spec:
            if key not in SECTIONS:
                raise RuleError(f"{source}: unknown section {key!r}")
        self.hand = geometry.Hand.from_dict(spec.get("hand", {}))
        self.sampling = dict(spec.get("sampling", {}))
        self.properties = load_properties(spec.get("properties", {}), source)
        self.pair_properties = dict(spec.get("pair_properties", {}))
        for name, p in self.pair_properties.items():
            if p.get("function") not in PAIR_PROPERTIES:
                raise RuleError(
                    f"{source}: pair property {name!r} needs function in {sorted(PAIR_PROPERTIES)}"
                )
        self.affordances = load_affordances(
            spec.get("affordances", {}), self.properties, self.pair_properties, source
        )
        deps = {
            n: (names(a.rule) & set(self.affordances)) if a.rule is not None else set()
            for n, a in self.affordances.items()
        }
        self.order = topological_order(deps)
        resolve_kinds(self.affordances, self.order, source)

    @classmethod
    def from_yaml(cls, path=None) -> "Hierarchy":
        path = path or config_path("affordances.yaml")
        return cls(load_yaml(path), source=str(path))

    @property
    def names(self) -> list[str]:
        return list(self.order)

    # -- sampling ---------------------------------------------------------------------
    def sample(
        self, primitives, spacing: float | None = None, orientations: int | None = None
    ) -> Scene:
        """
        Return the scene pose grid of ``primitives`` with this file's sampling.

        Sampled by :func:`.sampling.sample_scene`.
        """
        spacing = float(spacing or self.sampling.get("spacing", DEFAULT_SPACING))
        k = int(orientations or self.sampling.get("orientations", DEFAULT_ORIENTATIONS))
        bimanual = (
            self.sampling.get("bimanual", {})
            if any(a.bimanual for a in self.affordances.values())
            else None
        )
        return sample_scene(primitives, spacing, k, bimanual)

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
            out[name] = fit_masses(np.array(f, dtype=np.float64).reshape(n), p["certainty"])
        return self.derive_properties(out)

    def derive_properties(self, base: dict[str, Masses]) -> dict[str, Masses]:
        """
        Every property's per-primitive masses from given masses of the function properties.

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
        order = topological_order(
            {k: names(p["rule"]) if "rule" in p else set() for k, p in self.properties.items()}
        )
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

    def layout(self, scene: Scene, names_: set | None = None) -> dict[str, Placed]:
        """
        Where each affordance lives in ``scene``.

        Its pose grid and scene indices (pose pairs for bimanual).
        """
        out, pair_rows = {}, {}
        for name in self.order:
            if names_ is not None and name not in names_:
                continue
            a = self.affordances[name]
            idx, grid = scene.domain(a.kinds, a.bimanual)
            if a.bimanual:  # affordances sharing a domain share its arrays (see Target.memo)
                if id(idx) not in pair_rows:
                    pair_rows[id(idx)] = (
                        scene.pairs if len(idx) == len(scene.pairs) else scene.pairs[idx]
                    )
                idx = pair_rows[id(idx)]
            out[name] = Placed(grid, idx)
        return out

    def elementary_grid(self, name: str, scene: Scene, placed: Placed, eta: float) -> BeliefGrid:
        """Visual evidence of an elementary affordance: geometric fit discounted by ``eta``."""
        a = self.affordances[name]
        planes = [p for p in scene.primitives if isinstance(p, Plane)]
        idx = placed.scene_index
        f = np.zeros(len(idx))
        segments = list(by_primitive(scene.prim_index[idx], idx))
        if a.elementary in BATCHED and segments:
            # All primitives in one call, their poses primitive by primitive (as scenes hold them
            # already).
            parts = [np.arange(len(idx))[sel] for _, sel, _ in segments]
            order = np.concatenate(parts)
            rows = as_slice(idx[order])
            f[order] = BATCHED[a.elementary](
                [scene.primitives[i] for i, _, _ in segments],
                [len(x) for x in parts],
                scene.poses.positions[rows, 0],
                scene.poses.quaternions[rows, 0],
                self.hand,
                planes,
                **a.params,
            )
        else:
            fn = ELEMENTARY[a.elementary]
            for i, sel, rows in segments:
                prim = scene.primitives[i]
                kw = dict(a.params)
                if a.elementary in PERIODIC and self._whole_product(scene, i, rows):
                    kw["period"] = scene.orientations
                f[sel] = fn(
                    prim,
                    scene.poses.positions[rows, 0],
                    scene.poses.quaternions[rows, 0],
                    self.hand,
                    planes,
                    **kw,
                )
        # discount(fit_masses(f, 1.0), eta) without the intermediate arrays: the same operations.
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
        """
        Return True when ``rows`` are all of primitive i's poses, sampled as a product.

        That is, the primitive's sampler made positions x K orientations.
        """
        return (
            isinstance(rows, slice)
            and scene.primitives[i].kind in PRODUCT_KINDS
            and rows.start == scene.blocks[i]
            and rows.stop == scene.blocks[i + 1]
            and rows.step in (None, 1)
        )

    def evaluate(
        self, scene: Scene, eta: float = 0.5, hook: Callable | None = None, only: set | None = None
    ) -> dict[str, BeliefGrid]:
        """Visual belief grids of every affordance (or of ``only`` and what they need)."""
        if not 0.0 <= eta <= 1.0:
            raise ValueError("eta must lie in [0, 1]")
        wanted = self.closure(only) if only else set(self.order)
        layout = self.layout(scene, wanted)
        elementary = {
            n: self.elementary_grid(n, scene, layout[n], eta)
            for n in layout
            if self.affordances[n].elementary is not None
        }
        props = PropertyTable(
            self.property_masses(scene.primitives), [p.id for p in scene.primitives]
        )
        return self.evaluate_rules(layout, elementary, props, hook)

    def evaluate_rules(
        self,
        layout: dict[str, Placed],
        elementary: dict[str, BeliefGrid],
        props: PropertyTable,
        hook: Callable | None = None,
    ) -> dict[str, BeliefGrid]:
        """
        Compute the derived affordances from given elementary grids, in dependency order.

        ``layout`` places every affordance (pose grid + scene indices);
        ``elementary`` holds the grids of the elementary ones (visual evidence,
        or joint beliefs); ``hook(name, grid)`` may replace each result before
        anything that depends on it is evaluated.
        """
        results: dict[str, BeliefGrid] = {}
        maps: dict[str, IndexMap] = {}
        memo: dict = {}  # operands and properties gathered at a domain, shared by the rules on it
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
                m = self._eval(
                    a.rule, Target(placed, props, None, memo=memo), results, layout, maps
                )
                if _bare(
                    a.rule
                ):  # the masses of an operand itself (maybe memoized): the grid gets its own
                    m = Masses(*(x.copy() for x in m))
                g = BeliefGrid(placed.poses, *m, validate=False)
            if hook is not None:
                g = hook(name, g)
            results[name] = g
        return results

    def rule_masses(
        self,
        name: str,
        placed: Placed,
        operands: dict,
        layout: dict,
        props: PropertyTable,
        maps: dict | None = None,
    ) -> Masses:
        """
        Evaluate one derived affordance's rule at the poses of ``placed``.

        ``placed`` is all of its grid or some rows.
        """
        a = self.affordances[name]
        if a.rule is None:
            raise KeyError(f"{name} is elementary and has no rule")
        return self._eval(
            a.rule, Target(placed, props, None), operands, layout, {} if maps is None else maps
        )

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
        """Return the named affordances and everything their rules need."""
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

    def _eval(self, node, t: Target, results, layout, maps) -> Masses:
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
            # AND and OR are associative and commutative (Eq. 11): combine the per-primitive
            # properties of the chain per primitive (a few values), then with the rest of the chain
            # one primitive's block of poses at a time, instead of one pose-sized operation per
            # property (support = g_platform AND horizontal AND immobile) and a pose-sized copy of
            # each property.
            mine = tuple(o for o, is_local in zip(operands, local) if is_local)
            per = reduce(op, (self._eval_primitives(o, t.props) for o in mine))
            rest = [
                self._eval(o, t, results, layout, maps)
                for o, is_local in zip(operands, local)
                if not is_local
            ]
            return t.combine(op, reduce(op, rest), (type(node).__name__, mine), per)
        return op(
            self._eval(node.left, t, results, layout, maps),
            self._eval(node.right, t, results, layout, maps),
        )

    def _index_map(self, n: str, layout, maps) -> IndexMap:
        if n not in maps:
            idx = layout[n].scene_index  # affordances on one domain share its map
            maps[n] = next((m for m in maps.values() if m.source is idx), None) or IndexMap(idx)
        return maps[n]

    def _or_of_parts(self, operands, t: Target, results, layout, maps) -> Masses | None:
        """
        Return an OR chain of affordances that each cover one run of the target's poses, else None.

        Each affordance of the chain covers one run of the target's poses, or none of them.

        An operand is certainly false (0, 1, 0) where it has no poses, and
        OR with (0, 1, 0) keeps (b, d) exactly (b + 0 - b 0 = b, d 1 = d): for
        operands on disjoint runs (g_prismatic OR g_platform on the cylinders'
        and the planes' poses) the chain is their masses side by side, and
        operands without poses at the target drop out. The numbers are those
        of or_ applied left to right.
        """
        if not all(
            isinstance(o, Name) and o.name in self.affordances and o.name in results
            for o in operands
        ):
            return None
        parts = [t.part(results[o.name], self._index_map(o.name, layout, maps)) for o in operands]
        whole = [o for o, p in zip(operands, parts) if p is None]
        runs = sorted(
            (
                (p, results[o.name])
                for o, p in zip(operands, parts)
                if p is not None and p[0] < p[1]
            ),
            key=lambda r: r[0],
        )
        if whole and not runs and len(whole) < len(operands):
            m = reduce(or_, [self._eval(o, t, results, layout, maps) for o in whole])
            if len(whole) == 1:  # or_ with a certainly false operand: new arrays, u recomputed
                m = Masses(m.belief.copy(), m.disbelief.copy(), np.empty(len(m.belief)))
                remainder_into(*m)
            return m
        if whole or any(a[0][1] > b[0][0] for a, b in zip(runs, runs[1:])):
            return None  # overlapping operands: the general path
        n = len(t.scene_index)
        b, d = np.zeros(n), np.ones(n)
        for (lo, hi, src), grid in runs:
            b[lo:hi] = grid.belief[src:src + hi - lo]
            d[lo:hi] = grid.disbelief[src:src + hi - lo]
        m = Masses(b, d, np.empty(n))
        remainder_into(*m)
        return m

    def _per_primitive(self, node, props: PropertyTable) -> bool:
        """
        Return True for an expression of per-primitive properties only.

        Such an expression is the same at every pose of a primitive.
        """
        if isinstance(node, Name):
            return node.name in props.masses and node.name not in self.pair_properties
        if isinstance(node, Not):
            return self._per_primitive(node.operand, props)
        if isinstance(node, (And, Or)):
            return self._per_primitive(node.left, props) and self._per_primitive(node.right, props)
        return False

    def _eval_primitives(self, node, props: PropertyTable) -> Masses:
        """
        Evaluate a per-primitive expression on the property table's masses.

        The result has one value per primitive.
        """
        if isinstance(node, Name):
            return props.masses[node.name]
        if isinstance(node, Not):
            return not_(self._eval_primitives(node.operand, props))
        op = and_ if isinstance(node, And) else or_
        return op(
            self._eval_primitives(node.left, props), self._eval_primitives(node.right, props)
        )


def _chain(node, kind) -> list:
    """
    Return the operands of a chain of one binary operator, left to right.

    A AND b AND c -> [a, b, c].
    """
    if isinstance(node, kind):
        return _chain(node.left, kind) + _chain(node.right, kind)
    return [node]


def _bare(node) -> bool:
    """
    Return True for a rule that is a name, or NOT of one.

    Its masses are an operand's arrays, not new ones.
    """
    while isinstance(node, Not):
        node = node.operand
    return isinstance(node, Name)
