"""Safe arithmetic for angles in problem files: numbers, ``pi``, ``+ - * /`` and parentheses.

The text is parsed with :mod:`ast` and walked by hand; nothing is ever evaluated by Python, so
``__import__('os')`` or ``pi.real`` are errors, not code.
"""

from __future__ import annotations

import ast
import math
import operator

_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv}
_UNARY = {ast.UAdd: operator.pos, ast.USub: operator.neg}
ALLOWED = "a number or arithmetic on numbers and pi with + - * / and parentheses"


def evaluate(text: str) -> float:
    """The value of an angle expression such as ``-2*pi/3``; ValueError if it is anything else."""
    if len(text) > 200:
        raise ValueError("expression longer than 200 characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError:
        raise ValueError("not a valid expression") from None
    return float(_walk(tree.body))


def _walk(node: ast.AST) -> float:
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        return node.value
    if isinstance(node, ast.Name) and node.id == "pi":
        return math.pi
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        left, right = _walk(node.left), _walk(node.right)
        if isinstance(node.op, ast.Div) and right == 0:
            raise ValueError("division by zero")
        return _BINARY[type(node.op)](left, right)
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        return _UNARY[type(node.op)](_walk(node.operand))
    raise ValueError(f"'{ast.unparse(node)}' is not allowed")
