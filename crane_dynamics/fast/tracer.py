"""A tracer that records scalar arithmetic as straight-line code, written out as Python.

An algorithm written over plain Python numbers runs unchanged over :class:`Symbol` values: every
operation whose operands are not both constants appends one operation ``tN = ...`` to the
:class:`Trace` (:meth:`Trace.python_lines` writes them as Python, ``tN = ...``, in order), and returns
the new temporary. Constants fold (``0 * x = 0``, ``1 * x = x``,
``x + 0 = x``), and an operation seen before returns its earlier temporary, so a model's zero offsets
and repeated products cost nothing in the generated code. Constants are written with ``repr``, which
round-trips a double exactly.
"""

from __future__ import annotations

import math
from typing import Union

Scalar = Union[float, "Symbol"]


class Trace:
    """The operations recorded so far and the table of operations already emitted."""

    def __init__(self) -> None:
        #: ``(temporary, operation, operand texts)`` in order; operands are names or ``repr`` constants.
        self.ops: list[tuple[str, str, tuple[str, ...]]] = []
        self._seen: dict[tuple, Symbol] = {}
        self._count = 0

    def python_lines(self, live: list[str]) -> list[str]:
        """The operations that the names ``live`` depend on, as Python statements, in their order (``sin`` /
        ``cos`` / ``sqrt`` are :mod:`math`'s, which the generated module imports by those names). The
        temporaries nothing reads are left out."""
        needed = set(live)
        for name, _, texts in reversed(self.ops):
            if name in needed:
                needed.update(texts)
        return [f"{name} = {_body(op, texts)}" for name, op, texts in self.ops if name in needed]

    def input(self, expression: str) -> Symbol:
        """A named input, e.g. ``Symbol('q[0]')``."""
        return Symbol(self, expression)

    def emit(self, op: str, *args: Scalar) -> Symbol:
        key = (op, *[a.name if isinstance(a, Symbol) else repr(float(a)) for a in args])
        if key in self._seen:
            return self._seen[key]
        name = f"t{self._count}"
        self._count += 1
        self.ops.append((name, op, key[1:]))
        symbol = Symbol(self, name)
        self._seen[key] = symbol
        return symbol


def _body(op: str, texts: tuple[str, ...]) -> str:
    """One operation's right-hand side as Python text."""
    if op in ("sin", "cos", "sqrt"):
        return f"{op}({texts[0]})"
    if op == "neg":
        return f"-{texts[0]}"
    return f"{texts[0]} {op} {texts[1]}"


def _const(x: Scalar) -> float | None:
    return None if isinstance(x, Symbol) else float(x)


class Symbol:
    """A traced scalar: the name of a temporary or an input expression."""

    __slots__ = ("trace", "name")

    def __init__(self, trace: Trace, name: str):
        self.trace = trace
        self.name = name

    def __add__(self, other: Scalar) -> Scalar:
        return add(self, other)

    __radd__ = __add__

    def __sub__(self, other: Scalar) -> Scalar:
        return sub(self, other)

    def __rsub__(self, other: Scalar) -> Scalar:
        return sub(other, self)

    def __mul__(self, other: Scalar) -> Scalar:
        return mul(self, other)

    __rmul__ = __mul__

    def __truediv__(self, other: Scalar) -> Scalar:
        return div(self, other)

    def __rtruediv__(self, other: Scalar) -> Scalar:
        return div(other, self)

    def __neg__(self) -> Scalar:
        return self.trace.emit("neg", self)


def _trace_of(*xs: Scalar) -> Trace:
    return next(x.trace for x in xs if isinstance(x, Symbol))


def add(a: Scalar, b: Scalar) -> Scalar:
    ca, cb = _const(a), _const(b)
    if ca is not None and cb is not None:
        return ca + cb
    if ca == 0.0:
        return b
    if cb == 0.0:
        return a
    return _trace_of(a, b).emit("+", a, b)


def sub(a: Scalar, b: Scalar) -> Scalar:
    ca, cb = _const(a), _const(b)
    if ca is not None and cb is not None:
        return ca - cb
    if cb == 0.0:
        return a
    if ca == 0.0:
        return -b  # type: ignore[operator]
    return _trace_of(a, b).emit("-", a, b)


def mul(a: Scalar, b: Scalar) -> Scalar:
    ca, cb = _const(a), _const(b)
    if ca is not None and cb is not None:
        return ca * cb
    if ca == 0.0 or cb == 0.0:
        return 0.0
    if ca == 1.0:
        return b
    if cb == 1.0:
        return a
    if ca == -1.0:
        return -b  # type: ignore[operator]
    if cb == -1.0:
        return -a  # type: ignore[operator]
    return _trace_of(a, b).emit("*", a, b)


def div(a: Scalar, b: Scalar) -> Scalar:
    ca, cb = _const(a), _const(b)
    if ca is not None and cb is not None:
        return ca / cb
    if ca == 0.0:
        return 0.0
    if cb == 1.0:
        return a
    return _trace_of(a, b).emit("/", a, b)


def sin(x: Scalar) -> Scalar:
    c = _const(x)
    return math.sin(c) if c is not None else _trace_of(x).emit("sin", x)


def cos(x: Scalar) -> Scalar:
    c = _const(x)
    return math.cos(c) if c is not None else _trace_of(x).emit("cos", x)


__all__ = ["Scalar", "Symbol", "Trace", "add", "cos", "div", "mul", "sin", "sub"]
