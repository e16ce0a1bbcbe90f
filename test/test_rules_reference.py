"""
Every rule of config/affordances.yaml against an independent reference evaluator.

(And every rule of a variant of it with rule shapes the YAML does not use yet, see
:func:`variant_spec`, so that evaluation paths the YAML does not reach are checked too.)

The reference below is written from the definitions only and imports none of the
package's logic or rule parsing:

* the subjective-logic operators (Eq. 11, after Josang) on binary frames, with the
  uncertainty of AND / OR written out as Josang's products, not as 1 - b - d:

      AND: b = b1 b2,            d = d1 + d2 - d1 d2,  u = b1 u2 + u1 b2 + u1 u2
      OR:  b = b1 + b2 - b1 b2,  d = d1 d2,            u = d1 u2 + u1 d2 + u1 u2
      NOT: b = d1,               d = b1,               u = u1

  (Eq. 11 gives the beliefs; bel(NOT A) = 1 - pl(A) = d; the disbeliefs are the beliefs
  of the negations by De Morgan: d(A AND B) = bel(NOT A OR NOT B));
* the rule text is parsed by Python itself: AND -> &, OR -> |, NOT -> ~ keep the
  documented precedence (NOT tightest, then AND, then OR, all left-associative);
* a property is per primitive (Eq. 12: the same opinion at every pose of it; vacuous for a
  primitive the property table does not list), an affordance is certainly false (0, 1, 0)
  at poses outside its domain (the kinds its rule can hold on: AND intersects, OR unites,
  NOT and properties cover every kind), ``both(e)`` is e at the first hand AND e at the
  second, and the pair property ``span`` is the product of two logistic steps of the hand
  separation (from the float32 positions belief grids carry), masses (c f, c (1 - f), 1 - c).

The package is fed chosen opinions through its public entry points: elementary grids
and a :class:`PropertyTable` to ``Hierarchy.evaluate_rules``, the rule properties
(movable) from ``Hierarchy.derive_properties``, and chosen grids for intermediate
affordances through the ``hook`` (what the evidence-fusion node does). Hypothesis draws
the opinions, certain and vacuous ones included.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from affordance_ros.affordances.hierarchy import Hierarchy, PropertyTable
from affordance_ros.core.belief import BeliefGrid, Masses
from affordance_ros.core.primitives import Cylinder, Plane, Sphere

CONFIG = Path(__file__).resolve().parents[1] / "config" / "affordances.yaml"
SPEC = yaml.safe_load(CONFIG.read_text())
KINDS = frozenset({"plane", "cylinder", "sphere"})
ATOL = 1e-12


class Spec:
    """
    A hierarchy definition as the reference reads it, and the package's Hierarchy of it.

    The reference reads it as the YAML's dict.
    """

    def __init__(self, spec: dict):
        self.spec = spec
        self.affs = spec["affordances"]
        self.pair_props = spec.get("pair_properties", {})
        self.elementary = [n for n, a in self.affs.items() if "elementary" in a]
        self.derived = [n for n, a in self.affs.items() if "rule" in a]
        self.base_props = [n for n, p in spec["properties"].items() if "function" in p]
        self.hierarchy = Hierarchy(spec)

    def bimanual(self, name) -> bool:
        return bool(self.affs[name].get("bimanual"))

    def kinds_of(self, name: str) -> frozenset:
        if name in self.affs:
            a = self.affs[name]
            if "elementary" in a:
                return frozenset(a["applies_to"])
            return fold(
                parse_rule(a["rule"]),
                lambda n: Kinds(self.kinds_of(n)),
                both=lambda e: fold(e, lambda n: Kinds(self.kinds_of(n))),
            ).kinds
        return KINDS  # properties and pair properties hold on every kind


# -- the reference ---------------------------------------------------------------------------
class Op:
    """Opinions (b, d, u) on a binary frame, one per pose (or pose pair)."""

    def __init__(self, b, d, u):
        self.b, self.d, self.u = (np.asarray(x, dtype=np.float64) for x in (b, d, u))
        assert self.b.shape == self.d.shape == self.u.shape

    def _check(self, o):
        assert (
            self.b.shape == o.b.shape
        ), "operands over different poses: a unimanual name outside both()?"

    def __and__(self, o):
        self._check(o)
        return Op(
            self.b * o.b, self.d + o.d - self.d * o.d, self.b * o.u + self.u * o.b + self.u * o.u
        )

    def __or__(self, o):
        self._check(o)
        return Op(
            self.b + o.b - self.b * o.b, self.d * o.d, self.d * o.u + self.u * o.d + self.u * o.u
        )

    def __invert__(self):
        return Op(self.d, self.b, self.u)

    def at(self, rows):
        return Op(self.b[rows], self.d[rows], self.u[rows])

    @staticmethod
    def false(n):
        return Op(np.zeros(n), np.ones(n), np.zeros(n))


class Kinds:
    """The primitive kinds a rule can hold on."""

    def __init__(self, kinds):
        self.kinds = frozenset(kinds)

    def __and__(self, o):
        return Kinds(self.kinds & o.kinds)

    def __or__(self, o):
        return Kinds(self.kinds | o.kinds)

    def __invert__(self):
        return Kinds(KINDS)


class Expr:
    """A rule as a tree, built by Python's own parser through operator overloading."""

    def __init__(self, op, *args):
        self.op, self.args = op, args

    def __and__(self, o):
        return Expr("and", self, o)

    def __or__(self, o):
        return Expr("or", self, o)

    def __invert__(self):
        return Expr("not", self)


def parse_rule(text: str) -> Expr:
    py = re.sub(r"\bAND\b", "&", text, flags=re.IGNORECASE)
    py = re.sub(r"\bOR\b", "|", py, flags=re.IGNORECASE)
    py = re.sub(r"\bNOT\b", "~", py, flags=re.IGNORECASE)
    ns = Lazy(lambda n: Expr("name", n))
    ns["both"] = lambda e: Expr("both", e)
    return eval(py, {"__builtins__": {}}, ns)  # noqa: S307 (the rules of our own YAML)


class Lazy(dict):
    def __init__(self, fn):
        super().__init__()
        self.fn = fn

    def __missing__(self, key):
        value = self.fn(key)
        self[key] = value
        return value


def fold(e: Expr, name, both=lambda x: x):
    """Evaluate a rule tree with ``name(n)`` for its names and the operators of the values."""
    if e.op == "name":
        return name(e.args[0])
    if e.op == "not":
        return ~fold(e.args[0], name, both)
    if e.op == "both":
        return both(e.args[0])
    left, right = fold(e.args[0], name, both), fold(e.args[1], name, both)
    return left & right if e.op == "and" else left | right


def sigmoid(z):
    return 1.0 / (1.0 + np.exp(-z))


class Reference:
    """
    The whole hierarchy recomputed from the operands' opinions.

    ``elementary[n]``: Op at the poses of n's domain (in scene order); ``props[p]``: (b, d, u)
    per primitive of ``prim_ids`` (absent primitives: vacuous); ``overrides[n]``: an Op
    that replaces n's result for everything that uses n (the hook).
    """

    def __init__(self, spec: Spec, scene, elementary, props, prim_ids, overrides=None):
        self.spec, self.affs = spec, spec.affs
        self.scene = scene
        self.n = len(scene.poses)
        self.pairs = np.asarray(scene.pairs)
        self.elementary, self.props, self.overrides = elementary, props, overrides or {}
        self.row = {pid: i for i, pid in enumerate(prim_ids)}
        self.computed = {}  # rule results on the domain, before any override
        self.uni = Lazy(self._uni)  # name -> Op over the scene's poses
        self.bi = Lazy(self._bi)  # name -> Op over the scene's pose pairs

    def domain(self, name):
        """Scene pose indices (unimanual) or pair rows (bimanual) where ``name`` lives."""
        kinds = sorted(self.spec.kinds_of(name))
        codes = np.array([self.scene.primitives[i].kind for i in self.scene.prim_index])
        if self.spec.bimanual(name):
            return (
                np.flatnonzero(np.isin(codes[self.pairs[:, 0]], kinds))
                if len(self.pairs)
                else np.zeros(0, int)
            )
        return np.flatnonzero(np.isin(codes, kinds))

    def _result(self, name, total, value):
        """
        ``name``'s Op over all poses (pairs).

        Its own on its domain, certainly false elsewhere.
        """
        dom = self.domain(name)
        if "elementary" in self.affs[name]:
            m = self.elementary[name]
        else:
            m = value().at(dom)
            self.computed[name] = m
        m = self.overrides.get(name, m)
        out = Op.false(total)
        out.b[dom], out.d[dom], out.u[dom] = m.b, m.d, m.u
        return out

    def _uni(self, name):
        if name in self.props:
            b, d, u = (np.empty(self.n) for _ in range(3))
            for k, prim in enumerate(self.scene.primitives):
                rows = self.scene.prim_index == k
                i = self.row.get(prim.id)
                b[rows], d[rows], u[rows] = (
                    (0.0, 0.0, 1.0)
                    if i is None
                    else (self.props[name][0][i], self.props[name][1][i], self.props[name][2][i])
                )
            return Op(b, d, u)
        assert name in self.affs and not self.spec.bimanual(name), f"{name} is not unimanual"
        return self._result(
            name, self.n, lambda: fold(parse_rule(self.affs[name]["rule"]), self.uni.__getitem__)
        )

    def _both(self, e):
        m = fold(e, self.uni.__getitem__)  # e at every pose, then at the two hands of each pair
        return m.at(self.pairs[:, 0]) & m.at(self.pairs[:, 1])

    def _bi(self, name):
        if name in self.spec.pair_props:
            p = self.spec.pair_props[name]
            assert p["function"] == "span"
            lo, hi, w = p["params"]["min"], p["params"]["max"], p["params"]["width"]
            c = float(p.get("certainty", 1.0))
            pos = self.scene.poses.positions[:, 0].astype(np.float32).astype(np.float64)
            sep = np.linalg.norm(pos[self.pairs[:, 0]] - pos[self.pairs[:, 1]], axis=1)
            f = sigmoid((sep - lo) / w) * sigmoid((hi - sep) / w)
            return Op(c * f, c * (1 - f), np.full(len(f), 1 - c))
        if name in self.props:  # outside both(): the pair's primitive (both hands are on one)
            return self.uni[name].at(self.pairs[:, 0])
        assert name in self.affs and self.spec.bimanual(name), f"unimanual {name} outside both()"
        return self._result(
            name,
            len(self.pairs),
            lambda: fold(
                parse_rule(self.affs[name]["rule"]), self.bi.__getitem__, both=self._both
            ),
        )

    def evaluate(self):
        for name in self.affs:
            (self.bi if self.spec.bimanual(name) else self.uni)[name]
        return self.computed


# -- scenes ----------------------------------------------------------------------------------
def rect(center, normal, u, w, h, pid):
    n, u, c = (np.asarray(x, float) for x in (normal, u, center))
    v = np.cross(n, u)
    poly = np.array(
        [c + a * u * w / 2 + b * v * h / 2 for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    )
    return Plane(pid, n, -float(n @ c), poly)


TABLE = rect([1, 0, 0.75], [0, 0, 1], [1, 0, 0], 0.6, 0.4, 1)
WALL = rect([3, 0, 1.0], [-1, 0, 0], [0, 1, 0], 0.5, 0.5, 2)
BAR = Cylinder(3, np.array([1.5, 2.0, 1.0]), np.array([0, 1.0, 0]), 0.015, 0.6)
POLE = Cylinder(4, np.array([1.5, -2.0, 0.5]), np.array([0, 0, 1.0]), 0.02, 0.5)
KNOB = Sphere(5, np.array([0.0, -3.0, 1.0]), 0.02)
PRIMS = {
    # kinds interleaved: a cylinder's poses after the sphere's (no kind is one run of poses)
    "interleaved": [TABLE, WALL, BAR, KNOB, POLE],
    # kinds in blocks: the package's per-run fast paths (OR of disjoint operands, per-primitive
    # blocks)
    "blocks": [WALL, TABLE, POLE, BAR, KNOB],
}


def variant_spec() -> dict:
    """
    Return the YAML plus rules of shapes it does not have yet (a user may add them).

    OR with properties, NOT of an affordance, rule properties over rule properties, three-way OR,
    bimanual rules over bimanual affordances and NOT of a pair property; and a span of certainty
    0.8 that the 0.3 m pairs mostly fail.
    """
    spec = copy.deepcopy(SPEC)
    spec["pair_properties"]["span"] = {
        "function": "span",
        "certainty": 0.8,
        "params": {"min": 0.35, "max": 0.6, "width": 0.03},
    }
    spec["properties"]["portable"] = {"rule": "movable AND NOT large"}
    spec["properties"]["flat_or_big"] = {"rule": "horizontal or large"}
    spec["affordances"].update({
        "odd": {"rule": "NOT g_platform OR large AND g_spherical"},
        "grab_any": {"rule": "g_prismatic OR g_spherical OR g_platform"},
        "hold_or_flat": {"rule": "hold OR flat_or_big"},
        "chain": {"rule": "g_platform AND flat_or_big OR g_prismatic AND portable"},
        "not_turn": {"rule": "NOT turn AND portable"},
        "not_grab": {"rule": "NOT (g_prismatic OR g_spherical)"},
        "flat_ish": {"rule": "g_platform AND (horizontal OR large) AND NOT (vertical AND large)"},
        "bi_odd": {"bimanual": True, "rule": "bi_push OR both(NOT hold) AND NOT span"},
        "bi_mixed": {
            "bimanual": True,
            "rule": "both(g_platform) AND both(g_prismatic OR portable) OR bi_lift AND portable",
        },
    })
    return spec


SPECS = {"config": Spec(SPEC), "variant": Spec(variant_spec())}
CASES = {
    f"{s}/{p}": (SPECS[s], SPECS[s].hierarchy.sample(PRIMS[p], spacing=0.075, orientations=4))
    for s in SPECS
    for p in PRIMS
}
CONFIG_CASES = [k for k in CASES if k.startswith("config/")]
H = SPECS["config"].hierarchy


def test_the_config_is_what_the_package_loads():
    assert Hierarchy.from_yaml(CONFIG).names == H.names


def test_scenes_exercise_every_affordance():
    for spec, scene in CASES.values():
        layout = spec.hierarchy.layout(scene)
        assert set(layout) == set(spec.affs)
        for name, placed in layout.items():
            assert len(placed.scene_index) > 0, name


# -- opinions --------------------------------------------------------------------------------
unit = st.floats(0.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def opinion(draw):
    """(b, d, u): certain truth / falsehood, vacuous, dogmatic (u = 0), or any."""
    kind = draw(st.sampled_from(["true", "false", "vacuous", "dogmatic", "any", "any"]))
    if kind == "true":
        return 1.0, 0.0, 0.0
    if kind == "false":
        return 0.0, 1.0, 0.0
    if kind == "vacuous":
        return 0.0, 0.0, 1.0
    if kind == "dogmatic":
        b = draw(unit)
        return b, 1.0 - b, 0.0
    b, d = draw(unit), draw(unit)
    d *= 1.0 - b
    return b, d, 1.0 - b - d


@st.composite
def grid_opinions(draw, n: int):
    """Draw n opinions: a small palette of drawn opinions spread over the poses by a drawn seed."""
    palette = np.array(draw(st.lists(opinion(), min_size=1, max_size=4)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    pick = palette[rng.integers(0, len(palette), n)]
    return pick[:, 0].copy(), pick[:, 1].copy(), pick[:, 2].copy()


def assert_same(got: BeliefGrid, ref: Op, name: str):
    np.testing.assert_allclose(got.belief, ref.b, atol=ATOL, rtol=0, err_msg=f"{name}: belief")
    np.testing.assert_allclose(
        got.disbelief, ref.d, atol=ATOL, rtol=0, err_msg=f"{name}: disbelief"
    )
    np.testing.assert_allclose(
        got.uncertainty, ref.u, atol=ATOL, rtol=0, err_msg=f"{name}: uncertainty"
    )


def check_layout(scene, layout, ref: Reference):
    """
    Check that the package places each affordance on the reference's domain.

    Poses aligned with the scene's.
    """
    pos = scene.poses.positions[:, 0]
    for name, placed in layout.items():
        dom = ref.domain(name)
        if ref.spec.bimanual(name):
            np.testing.assert_array_equal(placed.scene_index, ref.pairs[dom], err_msg=name)
            for hand in (0, 1):
                np.testing.assert_array_equal(
                    placed.poses.positions[:, hand], pos[ref.pairs[dom, hand]]
                )
        else:
            np.testing.assert_array_equal(placed.scene_index, dom, err_msg=name)
            np.testing.assert_array_equal(placed.poses.positions[:, 0], pos[dom])


def draw_properties(data, spec: Spec, n_prims: int) -> dict:
    base = {}
    for p in spec.base_props:
        ops = np.array(data.draw(st.lists(opinion(), min_size=n_prims, max_size=n_prims), label=p))
        base[p] = (ops[:, 0].copy(), ops[:, 1].copy(), ops[:, 2].copy())
    return base


def reference_rule_properties(spec: Spec, base: dict) -> dict:
    """
    Compute the properties defined by rules, from the reference operators.

    Rules such as movable = NOT immobile, ...
    """
    out = {k: Op(*v) for k, v in base.items()}
    todo = {n: p["rule"] for n, p in spec.spec["properties"].items() if "rule" in p}
    while todo:
        progress = False
        for n, rule in list(todo.items()):
            try:
                out[n] = fold(parse_rule(rule), out.__getitem__)
            except KeyError:  # needs a rule property not yet evaluated
                continue
            del todo[n]
            progress = True
        assert progress, f"rule properties {sorted(todo)} refer to unknown names"
    return {n: (m.b, m.d, m.u) for n, m in out.items() if n not in base}


@settings(
    max_examples=25,
    phases=(Phase.explicit, Phase.reuse, Phase.generate),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(data=st.data(), case=st.sampled_from(sorted(CASES)))
def test_every_rule_matches_the_reference(data, case):
    """
    Belief, disbelief and uncertainty of every derived affordance match the reference.

    Of every derived affordance, unimanual and bimanual, for drawn elementary grids, drawn
    per-primitive properties (one primitive sometimes missing from the table), and drawn grids put
    in place of some intermediate affordances by the hook.

    (No shrinking: a shrink of these many draws takes minutes; a failure lists the drawn values as
    drawn.)
    """
    spec, scene = CASES[case]
    h = spec.hierarchy
    layout = h.layout(scene)
    n_prims = len(scene.primitives)
    el_values = {
        n: data.draw(grid_opinions(len(layout[n].scene_index)), label=n) for n in spec.elementary
    }
    base = draw_properties(data, spec, n_prims)
    prim_ids = [p.id for p in scene.primitives]
    drop = data.draw(
        st.none() | st.integers(0, n_prims - 1), label="primitive missing from the table"
    )
    if drop is not None:
        keep = [i for i in range(n_prims) if i != drop]
        prim_ids = [prim_ids[i] for i in keep]
        base = {k: tuple(x[keep] for x in v) for k, v in base.items()}
    replaced = data.draw(
        st.sets(st.sampled_from(spec.derived), max_size=4), label="replaced by the hook"
    )
    overrides = {
        n: data.draw(grid_opinions(len(layout[n].scene_index)), label=f"hook {n}")
        for n in sorted(replaced)
    }

    elementary = {n: BeliefGrid(layout[n].poses, *el_values[n]) for n in spec.elementary}
    props = PropertyTable(
        h.derive_properties({k: Masses(*v) for k, v in base.items()}), list(prim_ids)
    )
    computed = {}

    def hook(name, grid):
        computed[name] = grid
        return BeliefGrid(grid.poses, *overrides[name]) if name in overrides else grid

    out = h.evaluate_rules(layout, elementary, props, hook)
    assert set(out) == set(spec.affs) == set(computed)
    for name in overrides:  # the hook's grid is the result
        np.testing.assert_array_equal(out[name].belief, overrides[name][0])

    ref = Reference(
        spec,
        scene,
        {n: Op(*el_values[n]) for n in spec.elementary},
        {**base, **reference_rule_properties(spec, base)},
        prim_ids,
        {n: Op(*v) for n, v in overrides.items()},
    )
    expected = ref.evaluate()
    check_layout(scene, layout, ref)
    assert set(expected) == set(spec.derived)
    for name in spec.derived:
        assert_same(computed[name], expected[name], name)


@settings(max_examples=25, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), which=st.sampled_from(sorted(SPECS)))
def test_rule_properties_match_the_reference(data, which):
    spec = SPECS[which]
    base = draw_properties(data, spec, 4)
    got = spec.hierarchy.derive_properties({k: Masses(*v) for k, v in base.items()})
    ref = reference_rule_properties(spec, base)
    assert set(got) == set(spec.spec["properties"])
    assert ref, "the YAML has rule properties (movable)"
    for name, (b, d, u) in ref.items():
        np.testing.assert_allclose(got[name].belief, b, atol=ATOL, rtol=0)
        np.testing.assert_allclose(got[name].disbelief, d, atol=ATOL, rtol=0)
        np.testing.assert_allclose(got[name].uncertainty, u, atol=ATOL, rtol=0)
    for name in spec.base_props:  # given masses pass through unchanged
        np.testing.assert_array_equal(got[name].belief, base[name][0])


def test_derive_properties_needs_every_function_property():
    base = [k for k in SPECS["config"].base_props if k != "immobile"]
    with pytest.raises(KeyError, match="immobile"):
        H.derive_properties({k: Masses(np.ones(1), np.zeros(1), np.zeros(1)) for k in base})


@pytest.mark.parametrize("case", sorted(CASES))
def test_visual_evaluation_matches_the_reference(case):
    """
    Hierarchy.evaluate end to end (geometric fits, the YAML's certainties, eta).

    Every derived grid equals the reference composed from the package's elementary grids and
    property masses, and the property masses are the documented (c f, c (1 - f), 1 - c) of the
    geometric functions.
    """
    from affordance_ros.affordances import geometry

    spec, scene = CASES[case]
    h = spec.hierarchy
    eta = 0.7
    computed = {}
    h.evaluate(scene, eta=eta, hook=lambda n, g: computed.setdefault(n, g))
    layout = h.layout(scene)
    props = h.property_masses(scene.primitives)
    for name, p in spec.spec["properties"].items():
        if (
            "function" not in p or p["function"] == "immobile"
        ):  # immobile depends on the whole scene
            continue
        c = p.get("certainty", 1.0)
        f = np.array(
            [getattr(geometry, p["function"])(prim, **p["params"]) for prim in scene.primitives],
            float,
        )
        np.testing.assert_allclose(props[name].belief, c * f, atol=ATOL)
        np.testing.assert_allclose(props[name].disbelief, c * (1 - f), atol=ATOL)
        np.testing.assert_allclose(props[name].uncertainty, 1 - c, atol=ATOL)
    for name in spec.elementary:  # (f, 1 - f, 0) discounted by eta
        g = computed[name]
        np.testing.assert_allclose(g.uncertainty, 1 - eta, atol=ATOL)
        np.testing.assert_allclose(g.belief + g.disbelief, eta, atol=ATOL)
    base = {k: tuple(props[k]) for k in spec.base_props}
    ref = Reference(
        spec,
        scene,
        {n: Op(*computed[n].masses) for n in spec.elementary},
        {**base, **reference_rule_properties(spec, base)},
        [p.id for p in scene.primitives],
    )
    check_layout(scene, layout, ref)
    expected = ref.evaluate()
    for name in spec.derived:
        assert_same(computed[name], expected[name], name)
    # Not vacuous comparisons: every derived affordance has some belief or disbelief somewhere.
    for name in spec.derived:
        g = computed[name]
        assert g.belief.max() > 1e-3 or g.disbelief.max() > 1e-3, name


@settings(
    max_examples=15,
    phases=(Phase.explicit, Phase.reuse, Phase.generate),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(data=st.data(), case=st.sampled_from(sorted(CASES)))
def test_rules_at_some_rows_match_the_reference(data, case):
    """
    The rules at a drawn subset of an affordance's poses equal the reference there.

    Hierarchy.rule_masses at a drawn subset of an affordance's poses (what the evidence state
    re-derives after an observation touched them), with drawn grids of the operands, equals the
    reference there.
    """
    spec, scene = CASES[case]
    h = spec.hierarchy
    layout = h.layout(scene)
    operands = {
        n: data.draw(grid_opinions(len(layout[n].scene_index)), label=n) for n in spec.affs
    }
    base = draw_properties(data, spec, len(scene.primitives))
    prim_ids = [p.id for p in scene.primitives]
    props = PropertyTable(h.derive_properties({k: Masses(*v) for k, v in base.items()}), prim_ids)
    grids = {n: BeliefGrid(layout[n].poses, *operands[n]) for n in spec.affs}
    # Every affordance's own drawn grid is what the rules above it use (as the joint beliefs are).
    ref = Reference(
        spec,
        scene,
        {n: Op(*operands[n]) for n in spec.elementary},
        {**base, **reference_rule_properties(spec, base)},
        prim_ids,
        {n: Op(*operands[n]) for n in spec.derived},
    )
    expected = ref.evaluate()
    maps = {}
    for name in spec.derived:
        n = len(layout[name].scene_index)
        rows = np.array(
            sorted(data.draw(st.sets(st.integers(0, n - 1), min_size=1, max_size=12), label=name))
        )
        m = h.rule_masses(name, layout[name].subset(rows), grids, layout, props, maps)
        want = expected[name].at(rows)
        for got, ref_x, what in zip(
            m, (want.b, want.d, want.u), ("belief", "disbelief", "uncertainty")
        ):
            np.testing.assert_allclose(
                np.broadcast_to(got, (len(rows),)),
                ref_x,
                atol=ATOL,
                rtol=0,
                err_msg=f"{name} {what} at rows {rows}",
            )
