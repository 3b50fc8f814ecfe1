"""Writing a validated spec back: the TOML's shape as a dict, and TOML text.

:func:`spec_to_dict` is the inverse of the validation of :func:`symabs.spec.parse.parse_raw`:
every number is written exactly (an integer as a TOML integer, any other rational as a
``"p/q"`` string, which :func:`symabs.core.exact.to_fraction` reads back to the same
Fraction), dynamics as their source text in the restricted language, optional fields only
when given.  :func:`spec_to_toml` renders that dict as TOML (one ``[section]`` per table,
agents and regions as inline tables), so ``parse_spec(spec_to_toml(s))`` is ``s`` again up
to ``source`` and ``text`` (tested on every bundled example in ``tests/test_spec_build.py``).
``design.m`` is written as read, that is at most N (docs/spec.md: m >= N is m = N).

Examples
--------
>>> from symabs.spec.parse import parse_spec
>>> s = parse_spec('[agents]\\n1 = { neighbors = [2], dynamics = "x2 - x1" }\\n'
...                '2 = { dynamics = "0" }\\n[bounds]\\nvmax = 0.25\\n')
>>> print(spec_to_toml(s), end="")
[agents]
1 = { neighbors = ["2"], dynamics = "x2 - x1" }
2 = { neighbors = [], dynamics = "0" }
<BLANKLINE>
[bounds]
vmax = "1/4"
"""

from __future__ import annotations

import json
import re
from fractions import Fraction
from typing import Any

from ..core.exact import fraction_str

__all__ = ["spec_to_dict", "spec_to_toml", "exact_value", "toml_value"]

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")
_INT = re.compile(r"^-?[0-9]+$")


def exact_value(q: Fraction) -> int | str:
    """An exact rational as TOML writes it back: an int, or the string ``"p/q"``."""
    return q.numerator if q.denominator == 1 else fraction_str(q)


def _vec(v: tuple[Fraction, ...]) -> list[int | str]:
    return [exact_value(x) for x in v]


def _region(r: Any) -> Any:
    if r.kind == "cells":
        return [list(c) for c in r.cells]
    if r.kind == "box":
        return {"box": [[exact_value(a), exact_value(b)] for a, b in r.box]}
    return {"center": _vec(r.center), "radius": exact_value(r.radius)}


def _tidy(v: Any) -> Any:
    """A region's JSON (exact numbers as ``"p/q"`` strings) with integral numbers as ints."""
    if isinstance(v, dict):
        return {k: _tidy(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_tidy(x) for x in v]
    if isinstance(v, str) and _INT.match(v):
        return int(v)
    return v


def _tasks(t: Any) -> dict[str, Any]:
    """``[tasks]``: shared obstacles and separation, named regions and predicates, and each
    agent's task as :meth:`symabs.spec.tasks.AgentTask.to_json` gives it (regions inline)."""
    out: dict[str, Any] = {}
    if t.min_distance is not None:
        out["min_distance"] = exact_value(t.min_distance)
    if t.obstacles:
        out["obstacles"] = [_region(o) for o in t.obstacles]
    if t.regions:
        out["regions"] = {k: _tidy(r.to_json()) for k, r in t.regions.items()}
    if t.predicates:
        out["predicates"] = {k: p.text() for k, p in t.predicates.items()}
    names = {json.dumps(r.to_json(), sort_keys=True): k for k, r in t.regions.items()}
    for aid, task in t.agents.items():
        entry = task.to_json()
        out[aid] = {
            k: (v if k in ("ltl", "keep", "mode") else _named(_tidy(v), names))
            for k, v in entry.items()
            if v != [] and v is not None
        }
    return out


_REGION_KEYS = {"box", "center", "radius", "cells"}


def _named(v: Any, names: dict[str, str]) -> Any:
    """A region of ``[tasks.regions]`` by its name (as the spec refers to it), others as given
    (an inline region equal to a named one is written as the name too)."""
    if isinstance(v, dict) and v and set(v) <= _REGION_KEYS:
        key = json.dumps(_strings(v), sort_keys=True)
        return names.get(key, v)
    if isinstance(v, dict):
        return {k: _named(x, names) for k, x in v.items()}
    if isinstance(v, list):
        return [_named(x, names) for x in v]
    return v


def _strings(v: Any) -> Any:
    """Undo :func:`_tidy` (ints back to the strings of ``Region.to_json``), cells excepted."""
    if isinstance(v, dict):
        return {k: (x if k == "cells" else _strings(x)) for k, x in v.items()}
    if isinstance(v, list):
        return [_strings(x) for x in v]
    return str(v) if isinstance(v, int) and not isinstance(v, bool) else v


def _scenario(sc: Any) -> dict[str, Any]:
    out: dict[str, Any] = {
        "initial": {aid: _vec(x) for aid, x in sc.initial.items()},
        "horizon": exact_value(sc.horizon),
    }
    if sc.exogenous:
        out["exogenous"] = {aid: _vec(v) for aid, v in sc.exogenous.items()}
    if sc.plan_agent is not None:
        out["plan_agent"] = sc.plan_agent
    for key in ("plan_goal", "goal"):
        if getattr(sc, key) is not None:
            out[key] = _vec(getattr(sc, key))
    if sc.colors:
        out["colors"] = dict(sc.colors)
    return out


def _agents(spec: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for aid, a in spec.agents.items():
        entry: dict[str, Any] = {"neighbors": list(a.neighbors)}
        if a.dynamics is not None:
            entry["dynamics"] = a.dynamics.text
        if a.order:
            entry["order"] = list(a.order)
        out[aid] = entry
    return out


def spec_to_dict(spec: Any) -> dict[str, Any]:
    """The spec in the TOML's shape (plain dicts, lists, ints and strings; exact numbers)."""
    out: dict[str, Any] = {}
    if spec.system is not None:
        sysd: dict[str, Any] = {"dimension": spec.system.dimension}
        if spec.system.workspace is not None:
            sysd["workspace"] = [[exact_value(a), exact_value(b)] for a, b in spec.system.workspace]
        out["system"] = sysd
    if spec.parameters:
        out["parameters"] = {k: exact_value(v) for k, v in spec.parameters.items()}
    if spec.network is not None:
        net = spec.network
        out["network"] = {"agents": net.n, "neighbors": net.path, "dynamics": net.template.text}
    else:
        out["agents"] = _agents(spec)
    if spec.bounds is not None:
        b = spec.bounds
        out["bounds"] = {
            k: exact_value(getattr(b, k))
            for k in ("M", "L1", "L2", "vmax")
            if getattr(b, k) is not None
        }
    if spec.design is not None:
        d = spec.design
        dd: dict[str, Any] = {"m": d.m}
        for k in ("lambda_low", "lambda_high", "cbar", "dt", "dmax"):
            if getattr(d, k) is not None:
                dd[k] = exact_value(getattr(d, k))
        dd["zeta"] = d.zeta
        out["design"] = dd
    if spec.scenario is not None:
        out["scenario"] = _scenario(spec.scenario)
    if spec.tasks is not None:
        out["tasks"] = _tasks(spec.tasks)
    return out


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def toml_value(v: Any) -> str:
    """One TOML value (inline): ints, strings, lists and inline tables."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a TOML basic string
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        if not v:
            return "{}"
        return "{ " + ", ".join(f"{_key(k)} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"not a TOML value of a spec: {v!r}")


def _table(name: str, body: dict[str, Any]) -> list[str]:
    lines = [f"[{name}]"]
    lines += [f"{_key(k)} = {toml_value(v)}" for k, v in body.items()]
    return lines


def spec_to_toml(spec: Any) -> str:
    """The spec as TOML text that :func:`symabs.spec.parse.parse_spec` reads back equal."""
    d = spec_to_dict(spec)
    blocks: list[list[str]] = []
    for section, body in d.items():
        if section != "tasks":
            blocks.append(_table(section, body))
            continue
        shared = {k: v for k, v in body.items() if k in ("min_distance", "obstacles")}
        blocks.append(_table("tasks", shared))
        for aid, entry in body.items():
            if aid not in shared:  # an agent's task, or the regions / predicates tables
                blocks.append(_table(f"tasks.{_key(aid)}", entry))
    return "\n\n".join("\n".join(b) for b in blocks) + "\n"
