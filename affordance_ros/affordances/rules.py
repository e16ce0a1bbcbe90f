"""
Affordance rules as text: parsing and dependency analysis.

Grammar (case-insensitive keywords, left-associative, NOT binds tightest,
then AND, then OR)::

    expr   := term ("OR" term)*
    term   := factor ("AND" factor)*
    factor := "NOT" factor | "(" expr ")" | "both" "(" expr ")" | NAME

A NAME is an affordance, a primitive property or a pair property (bimanual
rules). ``both(e)`` evaluates the unimanual expression ``e`` at each of the
two poses of a bimanual pose pair and ANDs the results (Eq. 2 with Eq. 11).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

_TOKEN = re.compile(r"\s*(?:(?P<op>\(|\))|(?P<name>[A-Za-z_][A-Za-z0-9_]*))")
KEYWORDS = {"and", "or", "not", "both"}


class RuleError(ValueError):
    """A rule that cannot be parsed or refers to something undefined."""


@dataclass(frozen=True)
class Name:
    name: str


@dataclass(frozen=True)
class Not:
    operand: object


@dataclass(frozen=True)
class And:
    left: object
    right: object


@dataclass(frozen=True)
class Or:
    left: object
    right: object


@dataclass(frozen=True)
class Both:
    operand: object


def tokenize(text: str) -> list[str]:
    tokens, pos = [], 0
    text = text.strip()
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if not m or m.end() == pos:
            raise RuleError(
                f"cannot parse rule {text!r} at position {pos}: {text[pos:pos + 10]!r}"
            )
        tokens.append(m.group("op") or m.group("name"))
        pos = m.end()
        while pos < len(text) and text[pos].isspace():
            pos += 1
    return tokens


class _Parser:
    def __init__(self, text: str):
        self.text = text
        self.tokens = tokenize(text)
        self.i = 0

    def peek(self):
        return self.tokens[self.i].lower() if self.i < len(self.tokens) else None

    def take(self, expected=None):
        if self.i >= len(self.tokens):
            raise RuleError(
                f"rule {self.text!r} ends early" + (f", expected {expected!r}" if expected else "")
            )
        tok = self.tokens[self.i]
        if expected is not None and tok.lower() != expected:
            raise RuleError(f"rule {self.text!r}: expected {expected!r}, found {tok!r}")
        self.i += 1
        return tok

    def parse(self):
        node = self.expr()
        if self.i != len(self.tokens):
            raise RuleError(f"rule {self.text!r}: unexpected {self.tokens[self.i]!r}")
        return node

    def expr(self):
        node = self.term()
        while self.peek() == "or":
            self.take()
            node = Or(node, self.term())
        return node

    def term(self):
        node = self.factor()
        while self.peek() == "and":
            self.take()
            node = And(node, self.factor())
        return node

    def factor(self):
        tok = self.peek()
        if tok is None:
            raise RuleError(f"rule {self.text!r} ends early")
        if tok == "not":
            self.take()
            return Not(self.factor())
        if tok == "(":
            self.take()
            node = self.expr()
            self.take(")")
            return node
        if tok == "both":
            self.take()
            self.take("(")
            node = self.expr()
            self.take(")")
            return Both(node)
        if tok in KEYWORDS or tok == ")":
            raise RuleError(f"rule {self.text!r}: unexpected {self.tokens[self.i]!r}")
        return Name(self.take())


def parse(text: str):
    """Parse a rule into a small AST of Name / Not / And / Or / Both nodes."""
    if not isinstance(text, str) or not text.strip():
        raise RuleError(f"empty rule {text!r}")
    return _Parser(text).parse()


def names(node) -> set[str]:
    """Every NAME a rule refers to."""
    if isinstance(node, Name):
        return {node.name}
    if isinstance(node, (Not, Both)):
        return names(node.operand)
    return names(node.left) | names(node.right)


def has_both(node) -> bool:
    if isinstance(node, Both):
        return True
    if isinstance(node, Name):
        return False
    if isinstance(node, Not):
        return has_both(node.operand)
    return has_both(node.left) or has_both(node.right)


def topological_order(deps: dict[str, set[str]]) -> list[str]:
    """Order names so that each comes after everything it depends on; raise on cycles."""
    order, state = [], {}

    def visit(n, stack):
        if state.get(n) == "done":
            return
        if state.get(n) == "active":
            cycle = " -> ".join(stack[stack.index(n):] + [n])
            raise RuleError(f"affordance rules form a cycle: {cycle}")
        state[n] = "active"
        for d in sorted(deps.get(n, ())):
            if d in deps:
                visit(d, stack + [n])
        state[n] = "done"
        order.append(n)

    for n in deps:
        visit(n, [])
    return order
