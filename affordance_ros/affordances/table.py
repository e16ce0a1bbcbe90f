"""
The affordance table of docs/hierarchy.md, generated from the hierarchy YAML.

A test keeps the page in sync. Run ``python -m affordance_ros.affordances.table`` to print it.
"""

from __future__ import annotations

import sys

from .hierarchy import Hierarchy


def _params(d: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in d.items()) if d else "-"


def markdown_table(h: Hierarchy | None = None) -> str:
    h = h or Hierarchy.from_yaml()
    rows = [
        "| affordance | rule | parameters | what it means for the robot |",
        "|---|---|---|---|",
    ]
    for name in h.order:
        a = h.affordances[name]
        if a.elementary:
            rule = f"elementary `{a.elementary}` on {', '.join(sorted(a.kinds))}"
        else:
            rule = f"`{a.rule_text}`" + (" (pose pairs)" if a.bimanual else "")
        rows.append(f"| `{name}` | {rule} | {_params(a.params)} | {a.description} |")
    rows += [
        "",
        "| property | definition | certainty / parameters | meaning |",
        "|---|---|---|---|",
    ]
    for name, p in h.properties.items():
        if "rule" in p:
            rows.append(f"| `{name}` | rule | - | {p['description']} |")
        else:
            rows.append(
                f"| `{name}` | `{p['function']}` | certainty {p['certainty']:g};"
                f" {_params(p['params'])} | {p['description']} |"
            )
    for name, p in h.pair_properties.items():
        rows.append(
            f"| `{name}` (pairs) | `{p['function']}` | certainty {p.get('certainty', 1.0):g}; "
            f"{_params(p.get('params', {}))} | {p.get('description', '')} |"
        )
    return "\n".join(rows)


if __name__ == "__main__":
    sys.stdout.write(markdown_table() + "\n")
