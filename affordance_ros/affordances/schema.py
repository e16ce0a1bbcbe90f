"""
The schema of a hierarchy file (``config/affordances.yaml``).

Its tables of functions and its checks.

A hierarchy file has the sections ``hand`` (the embodiment,
:class:`geometry.Hand`), ``sampling``, ``properties`` (per-primitive beliefs
from geometry: ``{function, certainty, params}``, or a ``rule`` over other
properties), ``pair_properties`` (beliefs over pose pairs: ``span``) and
``affordances`` (each ``elementary: <function>`` with ``applies_to`` kinds and
``params``, or a ``rule`` over affordances and properties, optionally
``bimanual: true`` with ``both(...)``; every entry has a ``description``).
The functions here read and check those sections; :class:`.hierarchy.Hierarchy`
puts them together.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from . import geometry
from .rules import And, Both, Name, Not, RuleError, has_both, names, parse, topological_order

SECTIONS = ("hand", "properties", "pair_properties", "affordances", "sampling")

KINDS = ("plane", "cylinder", "sphere")
KIND_CODE = {k: i for i, k in enumerate(KINDS)}

ELEMENTARY = {
    "platform_grasp": lambda prim, pos, q, hand, planes, **kw: geometry.platform_grasp(
        prim, pos, q, hand, **kw
    ),
    "prismatic_grasp": geometry.prismatic_grasp,
    "spherical_grasp": geometry.spherical_grasp,
}
BATCHED = {
    "prismatic_grasp": geometry.prismatic_grasps,
    "spherical_grasp": geometry.spherical_grasps,
}
"""
Elementary functions that take the poses of many primitives at once.

They are called as ``fn(prims, counts, pos, q, ...)``.
"""
PERIODIC = {"platform_grasp"}
"""
Elementary functions that take ``period=K``.

The K is that of a primitive's whole grid of positions x K orientations.
"""
PROPERTIES = {
    "horizontal": geometry.horizontal,
    "vertical": geometry.vertical,
    "large": geometry.large,
    "immobile": geometry.immobile,
}
SCENE_PROPERTIES = {"immobile": geometry.immobile_all}
"""
Properties that depend on the other primitives.

They are evaluated for a whole scene at once (vectorized).
"""
NEEDS_SCENE = set(SCENE_PROPERTIES)
PAIR_PROPERTIES = {"span"}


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


def load_properties(props: dict, source: str = "<dict>") -> dict:
    """
    Return the ``properties`` section.

    Function properties with certainty and params, or rules over them.
    """
    out = {}
    for name, p in props.items():
        if "rule" in p:
            out[name] = {"rule": parse(p["rule"]), "description": p.get("description", "")}
        elif p.get("function") in PROPERTIES:
            c = float(p.get("certainty", 1.0))
            if not 0.0 <= c <= 1.0:
                raise RuleError(f"{source}: property {name!r}: certainty must lie in [0, 1]")
            out[name] = {
                "function": p["function"],
                "certainty": c,
                "params": dict(p.get("params", {})),
                "description": p.get("description", ""),
            }
        else:
            raise RuleError(
                f"{source}: property {name!r} needs a rule or a function in {sorted(PROPERTIES)}"
            )
    for name, p in out.items():
        if "rule" in p:
            unknown = names(p["rule"]) - set(out)
            if unknown:
                raise RuleError(f"{source}: property {name!r} refers to unknown {sorted(unknown)}")
    topological_order({n: names(p["rule"]) if "rule" in p else set() for n, p in out.items()})
    return out


def load_affordances(
    affs: dict, properties: dict, pair_properties: dict, source: str = "<dict>"
) -> dict:
    """
    Return the ``affordances`` section as :class:`AffordanceSpec` by name.

    Every rule is checked against the names it may use.
    """
    out = {}
    for name, a in affs.items():
        if not name.replace("_", "").isalnum() or name != name.lower():
            raise RuleError(f"{source}: affordance name {name!r} must be snake_case")
        bimanual = bool(a.get("bimanual", False))
        if "elementary" in a:
            fn = a["elementary"]
            if fn not in ELEMENTARY:
                raise RuleError(f"{source}: {name}: unknown elementary function {fn!r}")
            kinds = frozenset(a.get("applies_to", []))
            if not kinds or not kinds <= set(KINDS):
                raise RuleError(f"{source}: {name}: applies_to must list kinds from {KINDS}")
            if bimanual:
                raise RuleError(f"{source}: {name}: elementary affordances are unimanual")
            out[name] = AffordanceSpec(
                name, a.get("description", ""), kinds, False, fn, dict(a.get("params", {}))
            )
        elif "rule" in a:
            out[name] = AffordanceSpec(
                name,
                a.get("description", ""),
                frozenset(),
                bimanual,
                rule_text=a["rule"],
                rule=parse(a["rule"]),
            )
        else:
            raise RuleError(f"{source}: affordance {name!r} needs 'elementary' or 'rule'")
    known = set(out) | set(properties) | set(pair_properties)
    for a in out.values():
        if a.rule is None:
            continue
        unknown = names(a.rule) - known
        if unknown:
            raise RuleError(f"{source}: {a.name}: rule refers to unknown {sorted(unknown)}")
        if a.bimanual:
            check_bimanual(a.name, a.rule, False, out, pair_properties, source)
        else:
            if has_both(a.rule):
                raise RuleError(f"{source}: {a.name}: both(...) needs bimanual: true")
            bad = names(a.rule) & set(pair_properties)
            if bad:
                raise RuleError(
                    f"{source}: {a.name}: pair properties {sorted(bad)} need bimanual: true"
                )
            bad = [n for n in names(a.rule) if n in out and out[n].bimanual]
            if bad:
                raise RuleError(f"{source}: {a.name}: unimanual rule uses bimanual {bad}")
    return out


def check_bimanual(name, node, inside_both, affs, pair_properties, source: str = "<dict>") -> None:
    """
    Check that a bimanual rule uses unimanual affordances only inside both(...).

    Inside both(...) it must use unimanual affordances and nothing else; raise RuleError otherwise.
    """
    if isinstance(node, Name):
        if node.name in affs and not affs[node.name].bimanual and not inside_both:
            raise RuleError(
                f"{source}: {name}: unimanual {node.name!r} must appear inside both(...)"
            )
        if inside_both and (
            node.name in pair_properties or (node.name in affs and affs[node.name].bimanual)
        ):
            raise RuleError(
                f"{source}: {name}: {node.name!r} is not unimanual, cannot be inside both(...)"
            )
    elif isinstance(node, Both):
        check_bimanual(name, node.operand, True, affs, pair_properties, source)
    elif isinstance(node, Not):
        check_bimanual(name, node.operand, inside_both, affs, pair_properties, source)
    else:
        check_bimanual(name, node.left, inside_both, affs, pair_properties, source)
        check_bimanual(name, node.right, inside_both, affs, pair_properties, source)


def resolve_kinds(affordances: dict, order, source: str = "<dict>") -> None:
    """
    Set each rule's primitive kinds (its domain).

    AND intersects operand kinds, OR unites them, NOT is any.
    """
    all_kinds = frozenset(KINDS)

    def kinds_of(node):
        if isinstance(node, Name):
            a = affordances.get(node.name)
            return a.kinds if a is not None else all_kinds
        if isinstance(node, Not):
            return all_kinds
        if isinstance(node, Both):
            return kinds_of(node.operand)
        if isinstance(node, And):
            return kinds_of(node.left) & kinds_of(node.right)
        return kinds_of(node.left) | kinds_of(node.right)

    for n in order:
        a = affordances[n]
        if a.rule is not None:
            a.kinds = kinds_of(a.rule)
            if not a.kinds:
                raise RuleError(
                    f"{source}: {n}: rule {a.rule_text!r} can hold on no primitive kind"
                )
