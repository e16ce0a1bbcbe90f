"""
The joint belief of every affordance, from visual and selective evidence (Sec. IV, Fig. 1).

Per affordance a, three grids over the poses of a's newest visual grid:

* ``R_a``, the *prior*: for elementary affordances the visual grid itself
  (extensive evidence); for derived ones the rule of the hierarchy applied to
  the joint beliefs of its operands (so evidence climbs the hierarchy);
* ``S_a``, the *selective* evidence: every accepted observation of a,
  generalized by Eq. 8 and combined by the chosen rule, starting vacuous;
* ``J_a = R_a (+) S_a``, the joint belief that is published.

Order of application, and why it is consistent: affordances are processed
in the dependency order of the rules. An elementary joint belief is
visual (+) selective. A derived prior is the rule over joint operands, and
its joint belief adds the derived affordance's own observations. Dempster's
rule is commutative and associative, so J_a does not depend on the order in
which a's observations arrived, and a derived affordance never sees the
same piece of evidence twice: its visual grid from the evaluator (which is
the rule over *visual* operands) is not fused again; it only fixes the
poses. Without selective evidence the joint belief equals the visual grid.
(With ``rule='yager'`` the order of observations matters; Yager's rule is not
associative.)

Visual policy: the newest complete set of visual grids (all affordances
with the same stamp) replaces the previous visual evidence, because repeated
frames of the same view are not independent evidence. When the view changes
(new primitives, new poses) the selective evidence is re-generalized onto
the new poses from the stored observations; nothing is lost.

Evidence moves with its primitive. An observation that names its primitive is
*anchored* when it is accepted (the primitive's frame in the current view,
:mod:`affordance_ros.core.anchor`) and is applied, at every new view, where its
primitive is then:

1. the primitive of that id is where the anchored primitive was last seen (within
   ``reidentify_distance`` and ``reidentify_angle_deg``, radius within
   ``anchor_radius_tolerance``): the evidence follows that fit; an object moved in
   small steps between views is followed step by step;
2. else the primitive of that id has moved, by at most ``anchor_max_shift`` and
   ``anchor_max_turn_deg``: the evidence moves with it (a pulled drawer's handle;
   the tracker vouches that it is the same object);
3. else another primitive, of the same kind and radius, is where it was last seen,
   its origin too within ``reidentify_distance`` (the tracker lost the track and
   gave a new id): the evidence follows that one;
4. else a primitive whose track was born after the anchored one was last seen (ids
   only grow), compatible with a motion as in 2 and not slid along the bar or within
   the plane by more than ``reidentify_distance``: the nearest such takes the evidence
   (the tracker's gate is smaller than a pull: a drawer's handle pulled 15 cm out
   comes back as a new track, while its neighbours keep their old ids);
5. else the primitive is gone: the evidence stays where the primitive was last
   seen and decays, its eta halved every ``gone_half_life`` seconds (of the views'
   stamps) since then (0: dropped at once); it is whole again if the primitive
   comes back.

Keep ``reidentify_distance`` below the gap between neighbouring handles (3 cm by
default). Ids restart when primitive_extractor restarts: a bar that then takes
an anchored bar's id within ``anchor_max_shift`` inherits its evidence by rule 2.

Observations without a primitive, or without an anchor (journal records of
older versions), stay at their world poses.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..affordances.hierarchy import Hierarchy
from ..affordances.index import IndexMap, Placed, PropertyTable
from ..core.anchor import anchor_of, carry, compatible, slide
from ..core.belief import BeliefGrid, Masses, vacuous
from ..core.fusion import combination_rule
from ..core.generalization import (
    DEFAULT_CUTOFF,
    SelectiveObservation,
    fuse_selective,
    fuse_selective_batch,
    support,
)
from ..core.shape_kernel import generalize_on_primitive


@dataclass
class AffordanceState:
    placed: Placed
    prior: BeliefGrid
    selective: BeliefGrid
    joint: BeliefGrid
    conflict: np.ndarray  # K of J = R (+) S, per pose
    observations: list = field(default_factory=list)


class EvidenceError(ValueError):
    """Evidence that cannot be accepted (the state is unchanged)."""


KERNELS = ("primitive_frame", "isotropic")
"""
How a selective observation is spread (the ``kernel`` of :class:`EvidenceState`).

``isotropic``: Eq. 8 of the paper, a Gaussian on position times a vMF kernel
on orientation around the reference pose, whatever the poses were sampled on.
``primitive_frame``: an observation that names its primitive (``primitive_id``
>= 0) is spread in that primitive's frame (:mod:`affordance_ros.core.shape_kernel`:
along a bar up to its ends, around its axis, across a plane inside its
polygon) and onto no other primitive; observations that name no primitive,
bimanual ones, and every observation while the state knows no primitives
(:meth:`EvidenceState.set_primitives` was never called) still get Eq. 8. An
observation whose primitive is not in the current scene reaches no pose (it
stays in the journal and counts again if the primitive comes back).
"""


def _by_id(primitives) -> dict:
    return {int(p.id): p for p in primitives}


def _same_arrays(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def same_grid(a: BeliefGrid, ia, b: BeliefGrid, ib) -> bool:
    """Return True if two visual grids with their scene indices are equal value for value."""
    return len(a) == len(b) and _same_arrays(
        (
            a.poses.positions,
            a.poses.quaternions,
            a.poses.primitive_ids,
            a.belief,
            a.disbelief,
            ia,
        ),
        (b.poses.positions, b.poses.quaternions, b.poses.primitive_ids, b.belief, b.disbelief, ib),
    )


def same_properties(a: PropertyTable, b: PropertyTable) -> bool:
    """Return True if two property tables hold the same masses for the same primitives."""
    return (
        list(a.ids) == list(b.ids)
        and set(a.masses) == set(b.masses)
        and all(np.array_equal(np.asarray(a.masses[k]), np.asarray(b.masses[k])) for k in a.masses)
    )


def same_primitives(a: dict, b: dict) -> bool:
    """Return True if two {id: primitive} maps hold the same primitives, field for field."""
    if a.keys() != b.keys():
        return False
    for k, p in a.items():
        q = b[k]
        if type(p) is not type(q) or vars(p).keys() != vars(q).keys():
            return False
        for f, v in vars(p).items():
            w = vars(q)[f]
            if isinstance(v, np.ndarray) or isinstance(w, np.ndarray):
                if not np.array_equal(np.asarray(v), np.asarray(w)):
                    return False
            elif v != w:
                return False
    return True


class EvidenceState:
    def __init__(
        self,
        hierarchy: Hierarchy,
        names=None,
        *,
        cutoff: float = DEFAULT_CUTOFF,
        rule: str = "dempster",
        kernel: str = "isotropic",
        gone_half_life: float = 300.0,
        reidentify_distance: float = 0.03,
        reidentify_angle_deg: float = 10.0,
        anchor_max_shift: float = 0.5,
        anchor_max_turn_deg: float = 45.0,
        anchor_radius_tolerance: float = 0.01,
    ):
        if kernel not in KERNELS:
            raise EvidenceError(f"unknown kernel {kernel!r} (known: {', '.join(KERNELS)})")
        for label, value in (
            ("gone_half_life", gone_half_life),
            ("reidentify_distance", reidentify_distance),
            ("reidentify_angle_deg", reidentify_angle_deg),
            ("anchor_max_shift", anchor_max_shift),
            ("anchor_max_turn_deg", anchor_max_turn_deg),
            ("anchor_radius_tolerance", anchor_radius_tolerance),
        ):
            if not value >= 0:  # NaN fails too
                raise EvidenceError(f"{label} must be >= 0, got {value!r}")
        self.gone_half_life = float(gone_half_life)
        self._static = dict(
            radius_tol=float(anchor_radius_tolerance),
            max_shift=float(reidentify_distance),
            max_turn=float(np.radians(reidentify_angle_deg)),
        )
        self._moved = dict(
            radius_tol=float(anchor_radius_tolerance),
            max_shift=float(anchor_max_shift),
            max_turn=float(np.radians(anchor_max_turn_deg)),
        )
        self._frames: dict = {}  # primitive id -> its Anchor in the current view (stamp 0)
        # primitive id -> (time, Anchor, largest id then): when and where it was last seen
        self._seen: dict = {}
        self.kernel = kernel
        self.primitives: dict = (
            {}
        )  # primitive id -> primitive (geometry for the primitive-frame kernel)
        self.hierarchy = hierarchy
        self.names = hierarchy.closure(names) if names else set(hierarchy.order)
        self.order = [n for n in hierarchy.order if n in self.names]
        self.cutoff = float(cutoff)
        self.rule = rule
        self._combine = combination_rule(rule)
        self.props = PropertyTable({}, [])
        self.layout: dict[str, Placed] = {}
        self.visual: dict[str, BeliefGrid] = {}
        self.states: dict[str, AffordanceState] = {}
        self.pending: dict = {}  # stamp -> {name: (grid, scene_index)}
        self.observations: dict[str, list[SelectiveObservation]] = {n: [] for n in self.order}
        self.generation = None
        self._maps: dict[str, IndexMap] = {}
        self._scene_size: int | None = None
        self._has_props = False

    # -- inputs ---------------------------------------------------------------------------------
    def set_properties(self, props: PropertyTable, primitives=None) -> None:
        """
        Per-primitive property masses (from /primitives); recomputes when visual grids are there.

        ``primitives`` (the primitives themselves) give the frames of the
        primitive-frame kernel; without them the previous ones are kept.
        """
        unchanged = (
            self._has_props
            and same_properties(self.props, props)
            and (primitives is None or same_primitives(self.primitives, _by_id(primitives)))
        )
        self.props = props
        self._has_props = True
        if primitives is not None:
            self.set_primitives(primitives)
        if not (unchanged and self.states):
            self.recompute()

    def set_primitives(self, primitives) -> None:
        """
        Set the current primitives.

        No recomputation: :meth:`set_properties` and :meth:`offer_visual` do it.
        """
        self.primitives = _by_id(primitives)
        self._frames = {}
        for i, p in self.primitives.items():
            try:
                self._frames[i] = anchor_of(p)
            except TypeError:  # a kind without a frame: its evidence stays where it was made
                pass

    @property
    def ready(self) -> bool:
        """
        Return True once joint beliefs exist.

        They exist with a complete set of visual grids and the properties.
        """
        return bool(self.states)

    def offer_visual(
        self,
        name: str,
        grid: BeliefGrid,
        scene_index: np.ndarray,
        stamp,
        props: PropertyTable | None = None,
        primitives=None,
    ) -> bool:
        """
        Store a visual grid; once every affordance has one with this stamp, switch to that set.

        ``props`` are the properties of the primitives the grids were computed
        from, if known (else the last ones given to :meth:`set_properties`).
        Returns True when a new generation was adopted (the joint beliefs were
        recomputed if properties are known).
        """
        if name not in self.names:
            raise EvidenceError(f"unknown affordance {name!r} (known: {', '.join(self.order)})")
        bimanual = self.hierarchy.affordances[name].bimanual
        if (grid.poses.n_effectors == 2) != bimanual:
            raise EvidenceError(
                f"{name}: expected a {'bimanual' if bimanual else 'unimanual'} grid"
            )
        idx = np.asarray(scene_index)
        if len(idx) != len(grid) or (
            idx.size and (not np.issubdtype(idx.dtype, np.integer) or idx.min() < 0)
        ):
            raise EvidenceError(
                f"{name}: scene indices must be {len(grid)} non-negative integers, one per pose"
            )
        if self.generation is not None and stamp < self.generation:
            return False
        batch = self.pending.setdefault(stamp, {})
        batch[name] = (grid, idx)
        if len(batch) < len(self.order):
            return False
        self.pending = {s: b for s, b in self.pending.items() if s > stamp}
        unchanged = (
            self.states
            and set(batch) == set(self.visual)
            and all(
                same_grid(g, idx, self.visual[n], self.layout[n].scene_index)
                for n, (g, idx) in batch.items()
            )
            and (props is None or same_properties(self.props, props))
            and (primitives is None or same_primitives(self.primitives, _by_id(primitives)))
        )
        self.generation = stamp
        if unchanged:  # a new stamp of the same view: the joint beliefs stand as they are
            return True
        self.layout = {n: Placed(g.poses, idx) for n, (g, idx) in batch.items()}
        self.visual = {n: g for n, (g, _) in batch.items()}
        self._maps = {}
        self._scene_size = None
        if props is not None:
            self.props, self._has_props = props, True
        if primitives is not None:
            self.set_primitives(primitives)
        self.recompute()
        return True

    def validate_observations(self, name: str, observations) -> list[SelectiveObservation]:
        if name not in self.names:
            raise EvidenceError(f"unknown affordance {name!r} (known: {', '.join(self.order)})")
        obs = list(observations)
        if not obs:
            raise EvidenceError("no observations")
        e = 2 if self.hierarchy.affordances[name].bimanual else 1
        for o in obs:
            if o.positions.shape[0] != e:
                raise EvidenceError(
                    f"{name}: observations need {e} reference pose(s), got {o.positions.shape[0]}"
                )
            if o.primitive_id >= 0 and self.primitives and o.primitive_id not in self.primitives:
                raise EvidenceError(
                    f"{name}: primitive {o.primitive_id} is not in the current scene (primitives: "
                    f"{', '.join(str(i) for i in sorted(self.primitives))})"
                )
        now, last_id = self._now(), max(self._frames, default=-1)
        return [
            replace(o, anchor=replace(self._frames[o.primitive_id], stamp=now, last_id=last_id))
            if o.anchor is None and o.primitive_id in self._frames
            else o
            for o in obs
        ]

    def add_observations(self, name: str, observations) -> list[str]:
        """
        Fuse accepted observations (validate first; journal them before calling this).

        Returns the affordances whose joint belief changed.
        """
        obs = self.validate_observations(name, observations)
        self.observations[name].extend(obs)
        if not self.states:
            return []
        st = self.states[name]
        rows = self._fuse_selective(st.selective, self._placed(obs))
        self._update_joint(name, rows)
        touched = self._touched_mask()
        self._mark_touched(touched, name, rows)
        changed = [name]
        for dep in self.hierarchy.dependents(name):
            if dep not in self.states:
                continue
            hit = self._affected_rows(dep, touched)
            if hit.size == 0:
                continue
            self._update_prior(dep, hit)
            self._update_joint(dep, hit)
            self._mark_touched(touched, dep, hit)
            changed.append(dep)
        return changed

    # -- computation ----------------------------------------------------------------------------
    def _now(self) -> float:
        """Return the current view's stamp in seconds (0 before the first)."""
        g = self.generation
        if g is None:
            return 0.0
        if isinstance(g, tuple):
            return float(g[0]) + 1e-9 * float(g[1] if len(g) > 1 else 0)
        return float(g)

    def _where(self, o: SelectiveObservation, now: float):
        """
        Find where an anchored observation's primitive is now (the module docstring's 1-5).

        Returns (primitive id, its frame, eta factor).
        """
        pid = o.primitive_id
        seen_at, last, newest = self._seen.get(
            pid, (o.anchor.stamp, o.anchor, o.anchor.last_id if o.anchor.last_id >= 0 else np.inf)
        )
        mine = self._frames.get(pid)
        if mine is not None and (
            compatible(last, mine, **self._static) or compatible(last, mine, **self._moved)
        ):  # 1 and 2: the tracker kept the id; the fit is where it was, or it has moved
            found = pid, mine
        else:
            # 3: another id at the last place; the whole origin counts here (the tracker does
            # not vouch for it, and a coplanar front or a bar in line with this one is not it)
            near = [
                (float(np.linalg.norm(f.origin - last.origin)), j, f)
                for j, f in self._frames.items()
                if j != pid and compatible(last, f, **self._static)
            ]
            near = [t for t in near if t[0] <= self._static["max_shift"]]
            if not near:
                # 4: a track born since it was last seen (ids only grow) where it could have
                # moved to (the tracker lost it on the way: a drawer pulled 15 cm in one view),
                # not slid along the bar or within the plane (without the tracker's word, a bar
                # in line with it is another bar)
                near = [
                    (float(np.linalg.norm(f.origin - last.origin)), j, f)
                    for j, f in self._frames.items()
                    if j > newest
                    and compatible(last, f, **self._moved)
                    and slide(last, f) <= self._static["max_shift"]
                ]
            found = min(near, key=lambda t: (t[0], t[1]))[1:] if near else None
        if found is not None:
            self._seen[pid] = (now, found[1], max(self._frames, default=pid))
            return found[0], found[1], 1.0
        if self.gone_half_life == 0:
            return pid, last, 0.0
        return pid, last, 0.5 ** (max(0.0, now - seen_at) / self.gone_half_life)

    def _placed(self, obs) -> list:
        """
        Return the observations as they apply in the current view.

        Anchored ones are moved with their primitives or decayed; see the module docstring.
        """
        now = self._now()
        out = []
        for o in obs:
            if o.anchor is None or o.primitive_id < 0:
                out.append(o)
                continue
            pid, frame, factor = self._where(o, now)
            if factor < 1e-3:  # gone long ago (or at once with gone_half_life 0)
                continue
            pos, q = carry(o.positions, o.quaternions, o.anchor, frame)
            if pos is o.positions and pid == o.primitive_id and factor == 1.0:
                out.append(o)
            else:
                out.append(
                    replace(o, positions=pos, quaternions=q, eta=o.eta * factor, primitive_id=pid)
                )
        return out

    def _fuse_selective(self, grid: BeliefGrid, obs) -> np.ndarray:
        """
        Fuse observations into a selective grid in place.

        the rows that may have changed, ascending.

        Dempster's rule: all at once (``fuse_selective_batch``, equal to one by
        one because the rule is associative). Yager's rule is not associative:
        one by one, in arrival order.
        """
        if self.rule == "dempster":
            shaped = [o for o in obs if self._shaped(o, grid)]
            rows = fuse_selective_batch(
                grid, [o for o in obs if not self._shaped(o, grid)], cutoff=self.cutoff
            )
            return np.union1d(self._fuse_shaped(grid, shaped), rows) if shaped else rows
        rows_all = []
        for o in obs:
            if self._shaped(o, grid):
                rows_all.append(self._fuse_shaped(grid, [o]))
                continue
            fuse_selective(grid, o, cutoff=self.cutoff, rule=self.rule, inplace=True)
            r = support(grid.poses, o, self.cutoff)
            rows_all.append(np.arange(len(grid)) if isinstance(r, slice) else r)
        return np.unique(np.concatenate(rows_all)) if rows_all else np.zeros(0, dtype=np.intp)

    def _shaped(self, o: SelectiveObservation, grid: BeliefGrid) -> bool:
        """Tell whether ``o`` is spread in its primitive's frame (else by Eq. 8)."""
        return (
            self.kernel == "primitive_frame"
            and o.primitive_id >= 0
            and bool(self.primitives)
            and o.positions.shape[0] == 1
            and grid.poses.n_effectors == 1
        )

    def _fuse_shaped(self, grid: BeliefGrid, obs) -> np.ndarray:
        """
        Fuse observations spread in their primitives' frames, one by one.

        the rows that changed, ascending.
        """
        rows_all = []
        for o in obs:
            prim = self.primitives.get(o.primitive_id)
            if prim is None:  # its primitive is not in this scene: it reaches no pose
                continue
            try:
                rows, m = generalize_on_primitive(o, prim, grid.poses, self.cutoff)
            except TypeError:  # a primitive kind without a frame: Eq. 8
                rows, m = self._generalize_isotropic(o, grid)
            if rows.size == 0:
                continue
            view = Masses(grid.belief[rows], grid.disbelief[rows], grid.uncertainty[rows])
            fused, _ = self._combine(view, m)
            grid.belief[rows], grid.disbelief[rows], grid.uncertainty[rows] = fused
            rows_all.append(rows)
        return np.unique(np.concatenate(rows_all)) if rows_all else np.zeros(0, dtype=np.intp)

    def _generalize_isotropic(self, o: SelectiveObservation, grid: BeliefGrid):
        r = support(grid.poses, o, self.cutoff)
        rows = np.arange(len(grid)) if isinstance(r, slice) else np.sort(r)
        return rows, o.generalize(
            grid.poses.positions[rows], grid.poses.quaternions[rows], self.cutoff
        )

    def _index_map(self, name: str) -> IndexMap:
        if name not in self._maps:
            self._maps[name] = IndexMap(self.layout[name].scene_index)
        return self._maps[name]

    def _touched_mask(self) -> np.ndarray:
        """
        Return a False mask over the scene pose indices of all current grids.

        The mask is for :meth:`_mark_touched`.
        """
        if self._scene_size is None:  # largest scene index + 1, once per generation
            self._scene_size = max(
                (
                    int(np.max(p.scene_index)) + 1
                    for p in self.layout.values()
                    if np.size(p.scene_index)
                ),
                default=0,
            )
        return np.zeros(self._scene_size, dtype=bool)

    def _mark_touched(self, touched: np.ndarray, name: str, rows: np.ndarray) -> None:
        """
        Mark the scene poses of ``rows`` of ``name``'s grid as changed.

        Both hands of a bimanual row are marked.
        """
        if rows.size:
            touched[np.asarray(self.layout[name].scene_index)[rows].reshape(-1)] = True

    def _affected_rows(self, dep: str, touched: np.ndarray) -> np.ndarray:
        """
        Rows of ``dep``'s grid with a changed scene pose (for a pair: either pose), ascending.

        One gather from the mask of changed scene poses, instead of a set
        membership test of the whole grid per changed operand: this runs for
        every dependent affordance after each observation and dominated fusion.
        """
        idx = np.asarray(self.layout[dep].scene_index)
        if len(idx) == 0:
            return np.zeros(0, dtype=np.intp)
        hit = touched[idx].reshape(len(idx), -1)
        any_hit = hit[:, 0].copy()
        for c in range(
            1, hit.shape[1]
        ):  # columns one by one: any(axis=1) over 1 or 2 columns is slow
            any_hit |= hit[:, c]
        return np.flatnonzero(any_hit)

    def _update_prior(self, name: str, rows: np.ndarray) -> None:
        st = self.states[name]
        joints = {n: s.joint for n, s in self.states.items()}
        sub = self.layout[name].subset(rows)
        m = self.hierarchy.rule_masses(name, sub, joints, self.layout, self.props, self._maps)
        st.prior.belief[rows], st.prior.disbelief[rows], st.prior.uncertainty[rows] = m

    def _update_joint(self, name: str, rows: np.ndarray) -> None:
        st = self.states[name]
        pr = Masses(st.prior.belief[rows], st.prior.disbelief[rows], st.prior.uncertainty[rows])
        se = Masses(
            st.selective.belief[rows], st.selective.disbelief[rows], st.selective.uncertainty[rows]
        )
        m, k = self._combine(pr, se)
        st.joint.belief[rows], st.joint.disbelief[rows], st.joint.uncertainty[rows] = m
        st.conflict[rows] = k

    def recompute(self) -> None:
        """Rebuild every joint belief from the current visual grids and all observations."""
        if not self.visual or not self._has_props:
            return
        states: dict[str, AffordanceState] = {}

        def hook(name, prior: BeliefGrid) -> BeliefGrid:
            sel = BeliefGrid(prior.poses, *vacuous(len(prior)), validate=False)
            placed = self._placed(self.observations[name])
            if placed:
                self._fuse_selective(sel, placed)
                m, k = self._combine(prior.masses, sel.masses)
                joint = BeliefGrid(
                    prior.poses, *(np.array(x, dtype=np.float64) for x in m), validate=False
                )
            else:  # the vacuous belief is the identity: keep the prior bit for bit
                joint, k = prior.copy(), np.zeros(len(prior))
            states[name] = AffordanceState(
                self.layout[name],
                prior.copy(),
                sel,
                joint,
                np.asarray(k, dtype=np.float64),
                self.observations[name],
            )
            return joint

        elementary = {
            n: self.visual[n]
            for n in self.order
            if self.hierarchy.affordances[n].elementary is not None
        }
        self.hierarchy.evaluate_rules(self.layout, elementary, self.props, hook)
        self.states = states

    # -- outputs --------------------------------------------------------------------------------
    def joint(self, name: str) -> BeliefGrid:
        return self.states[name].joint

    def statistics(self, name: str) -> list[dict]:
        """
        Return statistics per primitive.

        Per primitive: observations on it, max and mean uncertainty, mean conflict m(a+) m(a-),
        mean K.
        """
        st = self.states[name]
        g = st.joint
        ids = g.poses.primitive_ids
        obs_prim = self.observation_primitives(name)
        out = []
        for pid in np.unique(ids):
            sel = ids == pid
            out.append({
                "primitive_id": int(pid),
                "observations": int(np.sum(obs_prim == pid)),
                "poses": int(sel.sum()),
                "max_uncertainty": float(g.uncertainty[sel].max()),
                "mean_uncertainty": float(g.uncertainty[sel].mean()),
                "mean_conflict": float(np.mean(g.belief[sel] * g.disbelief[sel])),
                "mean_K": float(st.conflict[sel].mean()),
            })
        return out

    def observation_primitives(self, name: str) -> np.ndarray:
        """
        Return the primitive of each observation of ``name``.

        The one it names, else that of the nearest grid pose (-1 if no grid).
        """
        obs = self.observations[name]
        if not obs or name not in self.states or len(self.states[name].joint) == 0:
            return np.full(len(obs), -1)
        poses = self.states[name].joint.poses
        tree = poses.spatial_index()
        _, i = tree.query(np.stack([o.positions.reshape(-1) for o in obs]))
        named = np.array([o.primitive_id for o in obs])
        return np.where(named >= 0, named, poses.primitive_ids[i])
