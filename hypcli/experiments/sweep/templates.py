"""The templates of spec parameters: `{expr}` filled from variables and axis values."""

from __future__ import annotations

import ast
import operator
import re
from typing import Any

from hypcli.errors import HypError


_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
        ast.FloorDiv: operator.floordiv, ast.Mod: operator.mod, ast.Div: operator.truediv}


def evaluate(expr: str, names: dict[str, Any], where: str) -> Any:
    """A template expression: numbers, strings and names joined by + - * / // %."""
    try:
        tree = ast.parse(expr.strip(), mode="eval")
    except SyntaxError:
        raise HypError(f"{where}: cannot read the expression '{expr}'") from None

    def walk(node: ast.AST) -> Any:
        if isinstance(node, ast.Expression):
            return walk(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float, str)):
            return node.value
        if isinstance(node, ast.Name):
            if node.id not in names:
                raise HypError(f"{where}: unknown name '{node.id}' in '{expr}' (known: "
                               f"{', '.join(sorted(names))})")
            return names[node.id]
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            try:
                return _OPS[type(node.op)](walk(node.left), walk(node.right))
            except (TypeError, ZeroDivisionError) as exc:
                raise HypError(f"{where}: '{expr}': {exc}") from None
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return -walk(node.operand)
        raise HypError(f"{where}: '{expr}' may use only numbers, names and + - * / // %")

    return walk(tree)


_WHOLE = re.compile(r"\{([^{}]+)\}")


def render(value: Any, names: dict[str, Any], where: str) -> Any:
    """Fill the templates of a parameter value; refs are kept for `resolve`."""
    if isinstance(value, str):
        whole = _WHOLE.fullmatch(value)
        if whole:
            return evaluate(whole.group(1), names, where)
        return _WHOLE.sub(lambda m: str(evaluate(m.group(1), names, where)), value)
    if isinstance(value, list):
        return [render(v, names, where) for v in value]
    if isinstance(value, dict):
        return {k: render(v, names, where) for k, v in value.items()}
    return value
