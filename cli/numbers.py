"""Numbers typed by people on the command line: ``"6pi"``, ``"-pi/2"``, ``"0:6pi"``.

:func:`parse_angle` and :func:`parse_theta_range` read them with :mod:`ast`, evaluating only
numbers, ``pi``/``tau`` and ``+ - * /``; nothing is ever passed to ``eval``.
"""

from __future__ import annotations

import ast
import math
import operator
import re
from collections.abc import Callable

import numpy as np

from meshmap.errors import ParameterError

__all__ = ["parse_angle", "parse_theta_range"]

_CONSTANTS = {"pi": math.pi, "\u03c0": math.pi, "tau": math.tau}
_NUMBER = r"(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
# "6pi", "0.5pi", "1e-3pi", "2tau": a number written directly before a constant means a product
_IMPLICIT_PRODUCT = re.compile(rf"(?<![\w.])({_NUMBER})(pi|\u03c0|tau)(?!\w)")
_BINARY: dict[type, Callable[[float, float], float]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
}
_UNARY: dict[type, Callable[[float], float]] = {ast.UAdd: operator.pos, ast.USub: operator.neg}
_MAX_ANGLE_TEXT = 200


def _angle_error(text: str, why: str) -> ParameterError:
    return ParameterError(
        f"cannot read {text!r} as a number: {why} (write e.g. 1.5, 6pi, -pi/2, 2*pi, 3.2e1)"
    )


def _evaluate(node: ast.AST, text: str) -> float:
    """Value of an arithmetic expression tree of numbers, ``pi``/``tau``, ``+ - * /``."""
    if isinstance(node, ast.Expression):
        return _evaluate(node.body, text)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise _angle_error(text, f"{node.value!r} is not a real number")
        try:
            return float(node.value)
        except OverflowError:
            raise _angle_error(text, "the number is too large") from None
    if isinstance(node, ast.Name):
        if node.id in _CONSTANTS:
            return _CONSTANTS[node.id]
        raise _angle_error(text, f"unknown name {node.id!r} (only pi and tau are known)")
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        return _UNARY[type(node.op)](_evaluate(node.operand, text))
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        left, right = _evaluate(node.left, text), _evaluate(node.right, text)
        try:
            return _BINARY[type(node.op)](left, right)
        except ZeroDivisionError:
            raise _angle_error(text, "division by zero") from None
    raise _angle_error(text, "only numbers, pi, tau, + - * / and parentheses are allowed")


def parse_angle(text: str) -> float:
    """Read a number typed by a person, with ``pi`` allowed: ``"6pi"``, ``"-pi/2"``, ``"1.5"``.

    The text is parsed with :mod:`ast` and only numbers, the names ``pi`` (also ``\u03c0``) and
    ``tau``, unary ``+``/``-``, binary ``+ - * /`` and parentheses are evaluated; nothing is
    ever passed to ``eval``. A number written directly before a constant is a product
    (``"0.5pi"`` is ``0.5 * pi``) that binds before ``/`` (``"1/2pi"`` is ``1 / (2 pi)``); a
    space between them is not a product (``"6 pi"`` is refused, as is ``"pi pi"``).

    Parameters
    ----------
    text : str
        The text, e.g. ``"6pi"``, ``"-pi/2"``, ``"2*pi"``, ``"3.2e1"``. A real number (not a
        bool) is accepted as it is.

    Returns
    -------
    float
        The finite value.

    Raises
    ------
    ParameterError
        When the text is empty, malformed, uses anything else, or is not finite.

    Examples
    --------
    >>> parse_angle("6pi") == 6 * math.pi
    True
    >>> parse_angle("-pi/2")
    -1.5707963267948966
    >>> parse_angle("3.2e1")
    32.0
    """
    if isinstance(text, (int, float, np.integer, np.floating)) and not isinstance(text, bool):
        value = float(text)
        if not math.isfinite(value):
            raise ParameterError(f"expected a finite number, got {value!r}")
        return value
    if not isinstance(text, str):
        raise ParameterError(f"expected a number as text, got {type(text).__name__}")
    source = text.strip().replace("\u2212", "-")  # accept a typographic minus sign
    if not source:
        raise _angle_error(text, "it is empty")
    if len(source) > _MAX_ANGLE_TEXT:
        raise _angle_error(text[:40] + "...", f"longer than {_MAX_ANGLE_TEXT} characters")
    expr = _IMPLICIT_PRODUCT.sub(r"(\1*\2)", source)
    try:
        tree = ast.parse(expr, mode="eval")
    except (SyntaxError, ValueError):
        raise _angle_error(text, "it is not an arithmetic expression") from None
    value = _evaluate(tree, text)
    if not math.isfinite(value):
        raise _angle_error(text, "the value is not finite")
    return value


def parse_theta_range(text: str) -> tuple[float, float]:
    """Read a parameter range ``"START:END"``, e.g. ``"0:6pi"`` or ``"-pi:pi"``.

    Parameters
    ----------
    text : str
        Two :func:`parse_angle` values separated by one colon.

    Returns
    -------
    (start, end) : tuple of float
        With ``end > start``.

    Raises
    ------
    ParameterError
        When the text is not ``START:END``, either end is malformed, or ``END <= START``.

    Examples
    --------
    >>> parse_theta_range("0:2pi") == (0.0, 2 * math.pi)
    True
    """
    if not isinstance(text, str):
        raise ParameterError(f"theta range must be text START:END, got {type(text).__name__}")
    parts = text.split(":")
    if len(parts) != 2 or not parts[0].strip() or not parts[1].strip():
        raise ParameterError(f"theta range must look like START:END (e.g. 0:6pi), got {text!r}")
    try:
        start, end = parse_angle(parts[0]), parse_angle(parts[1])
    except ParameterError as err:
        raise ParameterError(f"theta range {text!r}: {err}") from None
    if not end > start:
        raise ParameterError(
            f"theta range {text!r}: END must be greater than START (got {start:g}:{end:g})"
        )
    return start, end
