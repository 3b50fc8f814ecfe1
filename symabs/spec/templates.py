"""Dynamics templates of a ``[network]`` spec: one f for every agent (general:feedback:law).

A network of thousands of agents is not written agent by agent: ``[network] dynamics`` is
one expression of the restricted language (:mod:`symabs.spec.expressions`) in which

* ``x_i`` is the position of the agent itself,
* ``sum_j(E)`` is the sum of ``E`` over the agent's neighbours j in N_i, where ``E`` may
  read ``x_j`` (the neighbour) and ``x_i``; ``mean_j(E)`` is that sum divided by |N_i|.
  With N_i empty both are the zero vector (an agent without neighbours is driven by the
  rest of the template only).

For an agent with neighbours ``(j_1, ..., j_d)`` the template is *expanded* into an ordinary
expression of the language (``sum_j(x_j - x_i)`` becomes ``(x<j_1> - x<i>) + ... +
(x<j_d> - x<i>)``) and that text is parsed by the one restricted parser, so the template
adds no evaluation path of its own: nothing the user writes reaches ``eval``.

Two agents with the same number of neighbours get the same expansion up to renaming of the
agents (the expansion follows the order of N_i; the equivalence classes of
:mod:`symabs.model.agent_classes` compare expansions with placeholder ids).

Examples
--------
>>> t = DynamicsTemplate.parse("sat(mean_j(x_j - x_i), rho)")
>>> t.expand("1", ("2", "3"))
'sat((x2 - x1 + (x3 - x1)) / 2, rho)'
>>> t.expand("4", ())
'sat(0 * x4, rho)'
"""

from __future__ import annotations

import ast
import copy
from dataclasses import dataclass

from ..core.errors import ExpressionError

__all__ = ["DynamicsTemplate", "PLACEHOLDER_SELF", "placeholder_ids"]

_AGGREGATES = ("sum_j", "mean_j")
PLACEHOLDER_SELF = "s"  #: the agent itself in canonical expansions (``xs``)


def placeholder_ids(degree: int) -> tuple[str, ...]:
    """Canonical neighbour ids ``n1 .. nd`` of the expansions compared by classes."""
    return tuple(f"n{k + 1}" for k in range(degree))


def _err(text: str, msg: str) -> ExpressionError:
    return ExpressionError(f"network.dynamics {text!r}: {msg}")


@dataclass(frozen=True)
class DynamicsTemplate:
    """A parsed (not evaluated) dynamics template; see the module docstring."""

    text: str
    tree: ast.Expression
    uses_neighbours: bool

    @staticmethod
    def parse(text: str) -> DynamicsTemplate:
        """Check the template's own rules (the language is checked at expansion)."""
        if not isinstance(text, str):
            raise ExpressionError(f"network.dynamics must be a string; got {text!r}")
        if len(text) > 4000:
            raise _err(text[:40] + "...", "longer than 4000 characters")
        try:
            tree = ast.parse(text.strip(), mode="eval")
        except SyntaxError as exc:
            raise _err(text, f"syntax error ({exc.msg})") from None
        except (RecursionError, MemoryError, ValueError):
            raise _err(text, "nested too deeply or not parseable") from None
        uses = _check(tree.body, text, inside=False)
        return DynamicsTemplate(text, tree, uses)

    def expand(self, agent: str, neighbours: tuple[str, ...]) -> str:
        """The expression text of ``agent`` with neighbours ``neighbours`` (in this order)."""
        body = _Expand(agent, neighbours).visit(copy.deepcopy(self.tree.body))
        return ast.unparse(ast.fix_missing_locations(ast.Expression(body)))

    def canonical(self, degree: int) -> str:
        """The expansion with placeholder ids (``xs`` and ``xn1 .. xnd``)."""
        return self.expand(PLACEHOLDER_SELF, placeholder_ids(degree))


def _check(node: ast.AST, text: str, inside: bool) -> bool:
    """Reject misuse of x_i, x_j, sum_j, mean_j; True iff an aggregate occurs."""
    uses = False
    for child in ast.walk(node):
        if isinstance(child, ast.Call) and isinstance(child.func, ast.Name):
            if child.func.id in _AGGREGATES:
                if inside:
                    raise _err(text, f"{child.func.id} inside another neighbour aggregate")
                if len(child.args) != 1 or child.keywords:
                    raise _err(text, f"{child.func.id} takes one argument")
                for sub in ast.walk(child.args[0]):
                    if isinstance(sub, ast.Call):
                        f = getattr(sub.func, "id", None)
                        if f in _AGGREGATES:
                            raise _err(text, f"{f} inside another neighbour aggregate")
                uses = True
        if isinstance(child, ast.Name) and child.id == "x_j" and not _under_aggregate(node, child):
            raise _err(text, "x_j is read outside sum_j(...) / mean_j(...)")
        if (
            isinstance(child, ast.Name)
            and child.id.startswith("x")
            and child.id
            not in (
                "x_i",
                "x_j",
            )
        ):
            raise _err(
                text,
                f"reads {child.id}; a template reads x_i (the agent) and x_j (inside "
                "sum_j / mean_j) only",
            )
    return uses


def _under_aggregate(root: ast.AST, target: ast.AST) -> bool:
    for node in ast.walk(root):
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in _AGGREGATES
            and any(sub is target for arg in node.args for sub in ast.walk(arg))
        ):
            return True
    return False


class _Expand(ast.NodeTransformer):
    def __init__(self, agent: str, neighbours: tuple[str, ...]) -> None:
        self.agent, self.neighbours = agent, neighbours
        self.j: str | None = None

    def visit_Name(self, node: ast.Name) -> ast.AST:
        if node.id == "x_i":
            return ast.Name(f"x{self.agent}", ast.Load())
        if node.id == "x_j":
            return ast.Name(f"x{self.j}", ast.Load())
        return node

    def visit_Call(self, node: ast.Call) -> ast.expr:
        if not (isinstance(node.func, ast.Name) and node.func.id in _AGGREGATES):
            out = self.generic_visit(node)
            assert isinstance(out, ast.expr)
            return out
        if not self.neighbours:  # the zero vector, of the agent's shape
            return ast.BinOp(ast.Constant(0), ast.Mult(), ast.Name(f"x{self.agent}", ast.Load()))
        terms: list[ast.expr] = []
        for j in self.neighbours:
            self.j = j
            term = self.visit(copy.deepcopy(node.args[0]))
            assert isinstance(term, ast.expr)
            terms.append(term)
        self.j = None
        total = _balanced_sum(terms)
        if node.func.id == "mean_j" and len(terms) > 1:
            total = ast.BinOp(total, ast.Div(), ast.Constant(len(terms)))
        return total


def _balanced_sum(terms: list[ast.expr]) -> ast.expr:
    """t_1 + ... + t_d as a balanced tree (depth log2 d, so that a node of many neighbours
    stays within the language's nesting limit); the order of the terms is kept."""
    if len(terms) == 1:
        return terms[0]
    mid = len(terms) // 2
    return ast.BinOp(_balanced_sum(terms[:mid]), ast.Add(), _balanced_sum(terms[mid:]))
