"""Whitelist expression grammar for time-varying bounds, references and disturbances.

Bounds such as ``0.45 + 0.1*sin(t)`` (eq. 3 of [1], Section 4) arrive as text
from scenario files and from ROS parameters, i.e. possibly over the network.
They are therefore parsed by a small hand-written tokenizer and a
recursive-descent parser into an immutable tree; the text is never given to
``eval``, ``exec``, ``compile`` or a computer-algebra parser.

Grammar (usual precedence, ``**`` right-associative and binding tighter than
unary minus, as in Python: ``-2**2 == -4``, ``2**-1 == 0.5``)::

    expr    := term (('+' | '-') term)*
    term    := unary (('*' | '/') unary)*
    unary   := ('-' | '+') unary | power
    power   := primary ('**' unary)?
    primary := NUMBER | 't' | FUNC '(' expr ')' | '(' expr ')'
    FUNC    := 'sin' | 'cos' | 'exp' | 'tanh' | 'sqrt'
    NUMBER  := digits ['.' digits] [('e' | 'E') ['+' | '-'] digits]   (also '.5', '1.')

Limits and choices:

* At most :data:`MAX_LENGTH` characters, :data:`MAX_NESTING` nested
  parentheses / unary operators / powers, and trees at most
  :data:`MAX_DEPTH` deep (the evaluators are recursive).
* Constant subexpressions are folded while parsing, in floating point; a
  folded value that is not finite (``9**9**9``, ``exp(exp(exp(99)))``,
  ``1/0``, ``sqrt(-1)``) is refused. Work is bounded: no integer powers, a
  constant exponent of a non-constant base is limited to
  :data:`MAX_EXPONENT` in magnitude.
* A non-constant exponent is only accepted with a positive constant base
  (``2**t``); ``t**t`` or ``(-2)**t`` are refused, so that the derivative is
  always again an expression of this grammar (``d/dt c**g = ln(c) g' c**g``).
* Simplifications: constant folding and the identities ``0 + x``, ``x - 0``,
  ``0 * x``, ``1 * x``, ``x / 1``, ``x ** 1``, ``x ** 0``, ``--x``. The ``0 * x
  -> 0`` rule ignores that ``0 * inf`` is ``nan``.
* Evaluation never raises for a number: a result that leaves the reals or
  overflows is ``nan`` / ``inf`` (IEEE semantics, as numpy gives), for the
  caller to count.

References
----------
[1] Lou, Wen, Shavetov, Mathematics 13(15) 2336, 2025.

Examples
--------
>>> e = parse("0.45 + 0.1*sin(t)")
>>> round(e(0.0), 12)
0.45
>>> str(e.diff())
'0.1*cos(t)'
>>> str(parse("-(2.4*exp(-5*t) + 0.1)").diff())
'12*exp(-5*t)'
"""

from __future__ import annotations

import math
import re

import numpy as np

__all__ = ["ExprError", "Expr", "parse", "FUNCTIONS", "MAX_LENGTH", "MAX_NESTING", "MAX_DEPTH",
           "MAX_EXPONENT"]

MAX_LENGTH = 500
"""Longest accepted expression text, in characters."""
MAX_NESTING = 50
"""Deepest accepted nesting of parentheses, unary operators and powers."""
MAX_DEPTH = 100
"""Deepest accepted expression tree (after folding)."""
MAX_EXPONENT = 1000.0
"""Largest magnitude of a constant exponent of a non-constant base."""

FUNCTIONS = ("sin", "cos", "exp", "tanh", "sqrt")
"""The functions of one argument the grammar knows."""

_INF = math.inf
_NAN = math.nan


class ExprError(ValueError):
    """A refused expression: ``str()`` names the reason, the position and the text.

    Attributes
    ----------
    reason : str
        What is wrong, e.g. ``"unknown name 'x'"``.
    pos : int or None
        0-based character offset in ``text`` where the problem was found.
    text : str
        The expression text as given (``repr`` of it for a non-string).
    """

    def __init__(self, reason: str, text: object, pos: int | None = None):
        self.reason = reason
        self.pos = pos
        self.text = text if isinstance(text, str) else repr(text)
        super().__init__(self.describe())

    def describe(self, *, with_text: bool = True) -> str:
        """The message, optionally without the trailing ``(got '...')``."""
        msg = self.reason if self.pos is None else f"{self.reason} at position {self.pos}"
        if with_text:
            shown = self.text if len(self.text) <= 80 else self.text[:77] + "..."
            msg += f" (got {shown!r})"
        return msg


class _Refused(Exception):
    """Internal: a constructor refused to build a node (reason only, no position)."""


# ---------------------------------------------------------------------------
# tree nodes (immutable, structural equality)

class _Node:
    __slots__ = ("depth", "_hash")
    prec = 5  # printing precedence: 1 +-, 2 */, 3 unary -, 4 **, 5 atom

    def __setattr__(self, name, value):  # immutable once built
        raise AttributeError(f"{type(self).__name__} is immutable")

    def _init(self, **fields):
        for k, v in fields.items():
            object.__setattr__(self, k, v)


class _Const(_Node):
    __slots__ = ("value",)

    def __init__(self, value: float):
        self._init(value=float(value), depth=1, _hash=hash(("c", float(value))))

    @property
    def prec(self):
        return 3 if self.value < 0 or (self.value == 0 and math.copysign(1.0, self.value) < 0) else 5

    def __reduce__(self):
        return (_Const, (self.value,))

    def __eq__(self, other):
        return type(other) is _Const and (self.value == other.value
                                          and math.copysign(1, self.value) == math.copysign(1, other.value))

    def __hash__(self):
        return self._hash


class _Var(_Node):
    __slots__ = ()

    def __init__(self):
        self._init(depth=1, _hash=hash("t"))

    def __reduce__(self):
        return (_Var, ())

    def __eq__(self, other):
        return type(other) is _Var

    def __hash__(self):
        return self._hash


class _Neg(_Node):
    __slots__ = ("a",)
    prec = 3

    def __init__(self, a: _Node):
        self._init(a=a, depth=a.depth + 1, _hash=hash(("neg", a)))

    def __reduce__(self):
        return (_Neg, (self.a,))

    def __eq__(self, other):
        return self is other or (type(other) is _Neg and self._hash == other._hash and self.a == other.a)

    def __hash__(self):
        return self._hash


_BIN_PREC = {"+": 1, "-": 1, "*": 2, "/": 2, "**": 4}


class _Bin(_Node):
    __slots__ = ("op", "a", "b")

    def __init__(self, op: str, a: _Node, b: _Node):
        self._init(op=op, a=a, b=b, depth=max(a.depth, b.depth) + 1, _hash=hash((op, a, b)))

    @property
    def prec(self):
        return _BIN_PREC[self.op]

    def __reduce__(self):
        return (_Bin, (self.op, self.a, self.b))

    def __eq__(self, other):
        return self is other or (type(other) is _Bin and self._hash == other._hash and self.op == other.op
                                 and self.a == other.a and self.b == other.b)

    def __hash__(self):
        return self._hash


class _Call(_Node):
    __slots__ = ("fn", "a")

    def __init__(self, fn: str, a: _Node):
        self._init(fn=fn, a=a, depth=a.depth + 1, _hash=hash((fn, a)))

    def __reduce__(self):
        return (_Call, (self.fn, self.a))

    def __eq__(self, other):
        return self is other or (type(other) is _Call and self._hash == other._hash and self.fn == other.fn
                                 and self.a == other.a)

    def __hash__(self):
        return self._hash


_T = _Var()
_ZERO = _Const(0.0)
_ONE = _Const(1.0)


# ---------------------------------------------------------------------------
# float evaluation that never raises (IEEE results, like numpy's)

def _f_exp(x: float) -> float:
    try:
        return math.exp(x)
    except OverflowError:
        return _INF


def _f_sin(x: float) -> float:
    try:
        return math.sin(x)
    except ValueError:  # sin(inf)
        return _NAN


def _f_cos(x: float) -> float:
    try:
        return math.cos(x)
    except ValueError:
        return _NAN


def _f_sqrt(x: float) -> float:
    try:
        return math.sqrt(x)
    except ValueError:  # negative
        return _NAN


def _odd_integer(y: float) -> bool:
    return math.isfinite(y) and y == math.floor(y) and math.fmod(y, 2.0) != 0.0


def _f_pow(x: float, y: float) -> float:
    """``x**y`` as the array path computes it (:func:`_array_pow`): a negative base, ``-inf``
    included, to a non-integer power is NaN (C's ``pow(-inf, 0.5)`` is ``+inf``)."""
    if x == -_INF and y != math.floor(y):
        return _NAN
    try:
        return math.pow(x, y)
    except OverflowError:
        return -_INF if (x < 0 and _odd_integer(y)) else _INF
    except ValueError:
        if x == 0.0 and y < 0:  # pole: IEEE gives +-inf
            return math.copysign(_INF, x) if _odd_integer(y) else _INF
        return _NAN  # negative base, non-integer exponent


def _f_div(x: float, y: float) -> float:
    try:
        return x / y
    except ZeroDivisionError:
        if x == 0.0 or x != x:
            return _NAN
        return math.copysign(_INF, x) * math.copysign(1.0, y)


_FLOAT_FN = {"sin": _f_sin, "cos": _f_cos, "exp": _f_exp, "tanh": math.tanh, "sqrt": _f_sqrt}
_ARRAY_FN = {"sin": np.sin, "cos": np.cos, "exp": np.exp, "tanh": np.tanh, "sqrt": np.sqrt}


def _fold(value: float, what: str) -> _Const:
    if not math.isfinite(value):
        raise _Refused(f"constant {what} is not a finite number ({value})")
    return _Const(value)


# ---------------------------------------------------------------------------
# simplifying constructors (used by the parser and by diff)

def _neg_headed(n: _Node) -> bool:
    """``c*x`` or ``c/x`` with a negative constant ``c``."""
    return type(n) is _Bin and n.op in ("*", "/") and type(n.a) is _Const and n.a.value < 0


def _neg(a: _Node) -> _Node:
    ta = type(a)
    if ta is _Const:
        return _Const(-a.value)
    if ta is _Neg:
        return a.a
    if ta is _Bin:
        if a.op == "*" and type(a.a) is _Const:
            return _mul(_Const(-a.a.value), a.b)
        if a.op == "/" and type(a.a) is _Const:
            return _div(_Const(-a.a.value), a.b)
        if a.op == "-":
            return _sub(a.b, a.a)
        if a.op == "+" and type(a.b) is _Const:  # -(x + c) -> -x - c
            return _sub(_neg(a.a), a.b)
    return _Neg(a)


def _add(a: _Node, b: _Node) -> _Node:
    ca, cb = type(a) is _Const, type(b) is _Const
    if ca and cb:
        return _fold(a.value + b.value, f"{_fmt_num(a.value)} + {_fmt_num(b.value)}")
    if ca and a.value == 0:
        return b
    if cb and b.value == 0:
        return a
    if cb and b.value < 0:
        return _Bin("-", a, _Const(-b.value))
    if type(b) is _Neg:
        return _sub(a, b.a)
    if _neg_headed(b):
        return _sub(a, _BIN_CTOR[b.op](_Const(-b.a.value), b.b))
    if type(a) is _Neg and not ca:
        return _sub(b, a.a)
    return _Bin("+", a, b)


def _sub(a: _Node, b: _Node) -> _Node:
    ca, cb = type(a) is _Const, type(b) is _Const
    if ca and cb:
        return _fold(a.value - b.value, f"{_fmt_num(a.value)} - {_fmt_num(b.value)}")
    if cb and b.value == 0:
        return a
    if ca and a.value == 0:
        return _neg(b)
    if cb and b.value < 0:   # through _add: -x - (-c) must end as c - x, what -x + c parses to
        return _add(a, _Const(-b.value))
    if type(b) is _Neg:
        return _add(a, b.a)
    if _neg_headed(b):
        return _add(a, _BIN_CTOR[b.op](_Const(-b.a.value), b.b))
    return _Bin("-", a, b)


def _mul(a: _Node, b: _Node) -> _Node:
    ca, cb = type(a) is _Const, type(b) is _Const
    if ca and cb:
        return _fold(a.value * b.value, f"{_fmt_num(a.value)}*{_fmt_num(b.value)}")
    if cb:  # constants first
        a, b, ca, cb = b, a, True, False
    if ca:
        c = a.value
        if c == 0:
            return _ZERO
        if c == 1:
            return b
        if c == -1:
            return _neg(b)
        tb = type(b)
        if tb is _Bin and b.op == "*" and type(b.a) is _Const:
            return _mul(_fold(c * b.a.value, f"{_fmt_num(c)}*{_fmt_num(b.a.value)}"), b.b)
        if tb is _Neg:
            return _mul(_Const(-c), b.a)
        return _Bin("*", a, b)
    ta, tb = type(a), type(b)
    if ta is _Neg and tb is _Neg:
        return _mul(a.a, b.a)
    if ta is _Neg:
        return _neg(_mul(a.a, b))
    if tb is _Neg:
        return _neg(_mul(a, b.a))
    # bubble constant factors to the front: (c*x)*y -> c*(x*y), x*(c*y) -> c*(x*y)
    if ta is _Bin and a.op == "*" and type(a.a) is _Const:
        return _mul(a.a, _mul(a.b, b))
    if tb is _Bin and b.op == "*" and type(b.a) is _Const:
        return _mul(b.a, _mul(a, b.b))
    return _Bin("*", a, b)


def _div(a: _Node, b: _Node) -> _Node:
    ca, cb = type(a) is _Const, type(b) is _Const
    if cb and b.value == 0:
        raise _Refused("division by zero")
    if ca and cb:
        return _fold(a.value / b.value, f"{_fmt_num(a.value)}/{_fmt_num(b.value)}")
    if ca and a.value == 0:
        return _ZERO
    if cb and b.value == 1:
        return a
    if cb and b.value == -1:
        return _neg(a)
    if type(a) is _Neg:
        return _neg(_div(a.a, b))
    if type(b) is _Neg:
        return _neg(_div(a, b.a))
    return _Bin("/", a, b)


def _pow(a: _Node, b: _Node) -> _Node:
    ca, cb = type(a) is _Const, type(b) is _Const
    if ca and cb:
        x, y = a.value, b.value
        if x < 0 and y != math.floor(y):
            raise _Refused(f"constant {_fmt_num(x)}**{_fmt_num(y)} is not a real number")
        if x == 0 and y < 0:
            raise _Refused("division by zero (0 to a negative power)")
        return _fold(_f_pow(x, y), f"{_fmt_num(x)}**{_fmt_num(y)}")
    if cb:
        if b.value == 0:
            return _ONE
        if b.value == 1:
            return a
        return _Bin("**", a, b)
    if ca and a.value > 0:
        if a.value == 1:
            return _ONE
        return _Bin("**", a, b)
    raise _Refused("a non-constant exponent needs a positive constant base (use exp(...) instead)")


def _call(fn: str, a: _Node) -> _Node:
    if type(a) is _Const:
        x = a.value
        if fn == "sqrt" and x < 0:
            raise _Refused(f"sqrt of the negative constant {_fmt_num(x)}")
        return _fold(_FLOAT_FN[fn](x), f"{fn}({_fmt_num(x)})")
    return _Call(fn, a)


_BIN_CTOR = {"+": _add, "-": _sub, "*": _mul, "/": _div, "**": _pow}


# ---------------------------------------------------------------------------
# tokenizer

_TOKEN_RE = re.compile(
    r"[ \t\r\n]*(?:(?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<op>\*\*|[-+*/(),]))",
    re.ASCII,
)
_SPACE_RE = re.compile(r"[ \t\r\n]*", re.ASCII)
_JUNK = {
    "'": "strings are not allowed",
    '"': "strings are not allowed",
    "[": "brackets are not allowed (use parentheses)",
    "]": "brackets are not allowed (use parentheses)",
    "{": "braces are not allowed (use parentheses)",
    "}": "braces are not allowed (use parentheses)",
    "^": "unexpected character '^' (use ** for powers)",
}


def _lex(text: str, pos: int) -> tuple[tuple[str, str, int], int]:
    """The token at ``pos``: ``((kind, value, start), next_pos)``.

    Kinds ``num``, ``name``, ``op`` and ``end``. Lexing is on demand, so the
    first problem in reading order is the one reported.
    """
    m = _TOKEN_RE.match(text, pos)
    if m is None:
        start = _SPACE_RE.match(text, pos).end()
        if start >= len(text):
            return ("end", "", len(text)), start
        ch = text[start]
        if ch == ".":
            nxt = text[start + 1:start + 2]
            reason = ("attribute access is not allowed" if (nxt.isalpha() or nxt == "_")
                      else "unexpected '.'")
        else:
            reason = _JUNK.get(ch, f"unexpected character {ch!r}")
        raise ExprError(reason, text, start)
    kind = m.lastgroup
    return (kind, m.group(kind), m.start(kind)), m.end()


# ---------------------------------------------------------------------------
# parser

class _Parser:
    def __init__(self, text: str):
        self.text = text
        self.nesting = 0
        self.tok = None  # lexed on demand, so the first problem in reading order is reported
        self.scan = 0

    # helpers
    def _peek(self):
        if self.tok is None:
            self.tok, self.scan = _lex(self.text, self.scan)
        return self.tok

    def _next(self):
        tok = self._peek()
        if tok[0] != "end":
            self.tok = None
        return tok

    def _followed_by_paren(self) -> bool:
        """Whether the next non-blank character is ``(`` (without lexing further)."""
        start = _SPACE_RE.match(self.text, self.scan).end()
        return self.text.startswith("(", start)

    def _error(self, reason: str, pos: int | None) -> ExprError:
        return ExprError(reason, self.text, pos)

    def _build(self, ctor, pos, *args) -> _Node:
        try:
            node = ctor(*args)
        except _Refused as exc:
            raise self._error(str(exc), pos) from None
        if node.depth > MAX_DEPTH:
            raise self._error(f"expression too deeply nested (tree depth > {MAX_DEPTH})", pos)
        return node

    def _enter(self, pos: int) -> None:
        self.nesting += 1
        if self.nesting > MAX_NESTING:
            raise self._error(f"expression too deeply nested (more than {MAX_NESTING} levels)", pos)

    @staticmethod
    def _describe(tok) -> str:
        kind, value, _ = tok
        if kind == "end":
            return "end of input"
        if kind == "num":
            return f"number {value}"
        return f"{value!r}"

    # grammar
    def parse(self) -> _Node:
        node = self._expr()
        tok = self._peek()
        if tok[0] != "end":
            if tok[1] == ")":
                raise self._error("unmatched ')'", tok[2])
            if tok[1] == ",":
                raise self._error("commas are not allowed", tok[2])
            if tok[1] == "(":
                raise self._error("only sin, cos, exp, tanh, sqrt can be called", tok[2])
            raise self._error(f"expected an operator, got {self._describe(tok)}", tok[2])
        return node

    def _expr(self) -> _Node:
        node = self._term()
        while True:
            kind, value, pos = self._peek()
            if kind == "op" and value in ("+", "-"):
                self._next()
                rhs = self._term()
                node = self._build(_BIN_CTOR[value], pos, node, rhs)
            else:
                return node

    def _term(self) -> _Node:
        node = self._unary()
        while True:
            kind, value, pos = self._peek()
            if kind == "op" and value in ("*", "/"):
                self._next()
                rhs = self._unary()
                node = self._build(_BIN_CTOR[value], pos, node, rhs)
            else:
                return node

    def _unary(self) -> _Node:
        kind, value, pos = self._peek()
        if kind == "op" and value in ("-", "+"):
            self._next()
            self._enter(pos)
            operand = self._unary()
            self.nesting -= 1
            return operand if value == "+" else self._build(_neg, pos, operand)
        return self._power()

    def _power(self) -> _Node:
        base = self._primary()
        kind, value, pos = self._peek()
        if kind == "op" and value == "**":
            self._next()
            self._enter(pos)
            exponent = self._unary()
            self.nesting -= 1
            if type(exponent) is _Const and type(base) is not _Const and abs(exponent.value) > MAX_EXPONENT:
                raise self._error(f"exponent {_fmt_num(exponent.value)} too large "
                                  f"(|exponent| <= {MAX_EXPONENT:g})", pos)
            return self._build(_pow, pos, base, exponent)
        return base

    def _primary(self) -> _Node:
        kind, value, pos = self._next()
        if kind == "num":
            v = float(value)
            if not math.isfinite(v):
                raise self._error(f"number {value} is too large", pos)
            return _Const(v)
        if kind == "name":
            called = self._followed_by_paren()
            if not called and value not in FUNCTIONS:
                if value == "t":
                    return _T
                raise self._error(f"unknown name {value!r} (only 't' and the functions "
                                  f"{', '.join(FUNCTIONS)} are known)", pos)
            nxt = self._peek()
            if value == "t":
                if called:
                    raise self._error("'t' is not a function", nxt[2])
                return _T
            if value in FUNCTIONS:
                if not called:
                    raise self._error(f"function '{value}' needs its argument in parentheses", pos)
                self._next()
                self._enter(nxt[2])
                if self._peek()[1] == ")" and self._peek()[0] == "op":
                    raise self._error(f"{value}() takes exactly one argument (got none)", self._peek()[2])
                arg = self._expr()
                close = self._next()
                if close[0] == "op" and close[1] == ",":
                    raise self._error(f"{value}() takes exactly one argument (got more)", close[2])
                if not (close[0] == "op" and close[1] == ")"):
                    raise self._error(f"missing ')' to close '(' at position {nxt[2]}, got "
                                      f"{self._describe(close)}", close[2])
                self.nesting -= 1
                return self._build(_call, pos, value, arg)
            if called:
                raise self._error(f"unknown function {value!r}", nxt[2])
            raise self._error(f"unknown name {value!r} (only 't' and the functions "
                              f"{', '.join(FUNCTIONS)} are known)", pos)
        if kind == "op" and value == "(":
            self._enter(pos)
            if self._peek()[1] == ")" and self._peek()[0] == "op":
                raise self._error("empty parentheses", pos)
            node = self._expr()
            close = self._next()
            if not (close[0] == "op" and close[1] == ")"):
                if close[1] == ",":
                    raise self._error("commas are not allowed", close[2])
                raise self._error(f"missing ')' to close '(' at position {pos}, got {self._describe(close)}",
                                  close[2])
            self.nesting -= 1
            return node
        if kind == "end":
            raise self._error("expected a number, 't', a function or '(' but the input ended", pos)
        if value == ")":
            raise self._error("unexpected ')'", pos)
        if value == ",":
            raise self._error("commas are not allowed", pos)
        raise self._error(f"expected a number, 't', a function or '(', got {value!r}", pos)


# ---------------------------------------------------------------------------
# printing

def _fmt_num(v: float) -> str:
    if v == math.floor(v) and abs(v) < 1e15:
        return str(int(v)) if not (v == 0 and math.copysign(1, v) < 0) else "-0"
    return repr(v)


def _fmt(n: _Node) -> str:
    tn = type(n)
    if tn is _Const:
        return _fmt_num(n.value)
    if tn is _Var:
        return "t"
    if tn is _Call:
        return f"{n.fn}({_fmt(n.a)})"
    if tn is _Neg:
        inner = _fmt(n.a)
        return "-" + (f"({inner})" if n.a.prec < 4 else inner)
    op, a, b = n.op, n.a, n.b
    p = _BIN_PREC[op]
    sa, sb = _fmt(a), _fmt(b)
    if op == "**":
        if a.prec <= 4:
            sa = f"({sa})"
        if b.prec < 3:
            sb = f"({sb})"
        return f"{sa}**{sb}"
    if a.prec < p:
        sa = f"({sa})"
    if b.prec <= p:
        sb = f"({sb})"
    return f"{sa} {op} {sb}" if p == 1 else f"{sa}{op}{sb}"


# ---------------------------------------------------------------------------
# compilation into closures

def _match_scaled_call(n: _Node):
    """``(c, fn, k)`` if ``n`` is ``c*fn(k*t)`` (``c``, ``k`` may be absent), else None."""
    c = 1.0
    if type(n) is _Bin and n.op == "*" and type(n.a) is _Const:
        c, n = n.a.value, n.b
    if type(n) is not _Call:
        return None
    arg = n.a
    if type(arg) is _Var:
        return c, n.fn, 1.0
    if type(arg) is _Bin and arg.op == "*" and type(arg.a) is _Const and type(arg.b) is _Var:
        return c, n.fn, arg.a.value
    return None


def _scaled_call(c: float, fn: str, k: float):
    """``t -> c*fn(k*t)`` in one closure: the common shape of bounds (``0.1*sin(5*t)``)."""
    mf, safe = getattr(math, fn), _FLOAT_FN[fn]

    def scaled(t):
        try:
            return c * mf(k * t)
        except (ValueError, OverflowError):
            return c * safe(k * t)
    return scaled


def _compile_float(n: _Node):
    """Nested closures over ``math`` (never raising), ``f(t: float) -> float``."""
    tn = type(n)
    m = _match_scaled_call(n)
    if m is not None:
        if m[0] == 1.0 and m[2] == 1.0:
            return _FLOAT_FN[m[1]]
        return _scaled_call(*m)
    if tn is _Const:
        c = n.value
        return lambda t: c
    if tn is _Var:
        return lambda t: t
    if tn is _Call:
        fn = _FLOAT_FN[n.fn]
        if type(n.a) is _Var:
            return fn
        g = _compile_float(n.a)
        return lambda t: fn(g(t))
    if tn is _Neg:
        g = _compile_float(n.a)
        return lambda t: -g(t)
    op, a, b = n.op, n.a, n.b
    ka, kb = type(a), type(b)
    if op == "**":
        if kb is _Const:
            c = b.value
            if ka is _Var:
                if c == 2.0:
                    return lambda t: t * t
                return lambda t: _f_pow(t, c)
            f = _compile_float(a)
            if c == 2.0:
                def square(t):
                    v = f(t)
                    return v * v
                return square
            return lambda t: _f_pow(f(t), c)
        f, g = _compile_float(a), _compile_float(b)
        return lambda t: _f_pow(f(t), g(t))
    if op == "/":
        if kb is _Const:  # never zero (refused when built)
            c = b.value
            f = _compile_float(a)
            return lambda t: f(t) / c
        f, g = _compile_float(a), _compile_float(b)
        return lambda t: _f_div(f(t), g(t))
    if ka is _Const:
        c = a.value
        if kb is _Var:
            return {"+": lambda t: c + t, "-": lambda t: c - t, "*": lambda t: c * t}[op]
        g = _compile_float(b)
        return {"+": lambda t: c + g(t), "-": lambda t: c - g(t), "*": lambda t: c * g(t)}[op]
    if kb is _Const:
        c = b.value
        f = _compile_float(a)
        return {"+": lambda t: f(t) + c, "-": lambda t: f(t) - c, "*": lambda t: f(t) * c}[op]
    f, g = _compile_float(a), _compile_float(b)
    return {"+": lambda t: f(t) + g(t), "-": lambda t: f(t) - g(t), "*": lambda t: f(t) * g(t)}[op]


_ARRAY_OP = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide, "**": np.power}


def _compile_array(n: _Node):
    """Nested closures over numpy ufuncs, ``f(t: ndarray) -> ndarray or float``."""
    tn = type(n)
    if tn is _Const:
        c = n.value
        return lambda t: c
    if tn is _Var:
        return lambda t: t
    if tn is _Call:
        fn = _ARRAY_FN[n.fn]
        g = _compile_array(n.a)
        return lambda t: fn(g(t))
    if tn is _Neg:
        g = _compile_array(n.a)
        return lambda t: np.negative(g(t))
    if n.op == "**" and type(n.b) is _Const and n.b.value != math.floor(n.b.value):
        c = n.b.value
        f = _compile_array(n.a)
        return lambda t: _array_pow(f(t), c)
    ufunc = _ARRAY_OP[n.op]
    f, g = _compile_array(n.a), _compile_array(n.b)
    return lambda t: ufunc(f(t), g(t))


def _array_pow(base, c: float):
    """``base**c`` for a non-integer constant ``c``, as :func:`_f_pow` computes it per element.

    ``numpy.power`` takes ``c = 0.5`` as ``sqrt``: ``sqrt(-0.0) = -0.0`` where
    ``pow`` gives ``+0.0`` (``+ 0.0`` turns it into that: exact for every other
    value), and ``sqrt(-inf) = nan`` where ``pow`` gives ``+inf`` for other
    ``c``: a negative base, ``-inf`` included, to a non-integer power is NaN
    on both paths (as the constant folding refuses it).
    """
    out = np.power(base, c) + 0.0
    return np.where(base == -np.inf, np.nan, out)


# ---------------------------------------------------------------------------
# derivative

def _derivative(n: _Node, memo: dict) -> _Node:
    key = id(n)
    hit = memo.get(key)
    if hit is not None:
        return hit[1]
    d = _derive(n, memo)
    memo[key] = (n, d)  # keep n alive so its id is not reused
    return d


def _derive(n: _Node, memo: dict) -> _Node:
    tn = type(n)
    if tn is _Const:
        return _ZERO
    if tn is _Var:
        return _ONE
    if tn is _Neg:
        return _neg(_derivative(n.a, memo))
    if tn is _Call:
        da = _derivative(n.a, memo)
        if type(da) is _Const and da.value == 0:
            return _ZERO
        a, fn = n.a, n.fn
        if fn == "sin":
            outer = _call("cos", a)
        elif fn == "cos":
            outer = _neg(_call("sin", a))
        elif fn == "exp":
            outer = n
        elif fn == "tanh":
            outer = _sub(_ONE, _pow(n, _Const(2.0)))
        else:  # sqrt
            return _div(da, _mul(_Const(2.0), n))
        return _mul(da, outer)
    op, a, b = n.op, n.a, n.b
    da, db = _derivative(a, memo), _derivative(b, memo)
    if op == "+":
        return _add(da, db)
    if op == "-":
        return _sub(da, db)
    if op == "*":
        return _add(_mul(da, b), _mul(a, db))
    if op == "/":
        if type(b) is _Const:
            return _div(da, b)
        return _sub(_div(da, b), _div(_mul(a, db), _pow(b, _Const(2.0))))
    # '**'
    if type(b) is _Const:  # power rule
        c = b.value
        return _mul(da, _mul(b, _pow(a, _Const(c - 1.0))))
    # positive constant base (the only other kind the constructors allow)
    return _mul(db, _mul(_Const(math.log(a.value)), n))


# ---------------------------------------------------------------------------
# public object

class Expr:
    """A parsed expression of ``t``: callable, differentiable, immutable.

    ``expr(t)`` takes a Python/numpy scalar (returns ``float``, through nested
    closures over ``math``) or an array (returns a new float array of the same
    shape, vectorised). Values that overflow or leave the reals come back as
    ``inf`` / ``nan``; evaluation never raises for a number.

    Equality and hashing are structural (on the folded tree), so two texts
    that fold to the same tree compare equal.
    """

    __slots__ = ("_node", "_text", "_f", "_a", "_d")

    def __init__(self, node: _Node, text: str):
        object.__setattr__(self, "_node", node)
        object.__setattr__(self, "_text", text)
        object.__setattr__(self, "_f", _compile_float(node))
        object.__setattr__(self, "_a", _compile_array(node))
        object.__setattr__(self, "_d", None)

    def __setattr__(self, name, value):
        raise AttributeError("Expr is immutable")

    @property
    def text(self) -> str:
        """The source text (for a derivative: its printed form)."""
        return self._text

    @property
    def float_fn(self):
        """The compiled scalar closure ``f(t: float) -> float`` (for hot loops; no type dispatch)."""
        return self._f

    @property
    def is_constant(self) -> bool:
        """True if the expression does not depend on ``t``."""
        return type(self._node) is _Const

    def __call__(self, t):
        if type(t) is float:
            return self._f(t)
        if isinstance(t, (float, int, np.floating, np.integer)):
            return self._f(float(t))
        arr = np.asarray(t, dtype=float)
        with np.errstate(all="ignore"):
            res = self._a(arr)
        out = np.empty(arr.shape)
        out[...] = res
        return out

    def diff(self) -> "Expr":
        """The analytic derivative ``d/dt``, simplified (cached)."""
        d = self._d
        if d is None:
            try:
                node = _derivative(self._node, {})
            except _Refused as exc:
                raise ExprError(f"its derivative cannot be formed: {exc}", self._text) from None
            d = Expr(node, _fmt(node))
            object.__setattr__(self, "_d", d)
        return d

    def __str__(self) -> str:
        return _fmt(self._node)

    def __repr__(self) -> str:
        return f"Expr({self._text!r})"

    def __eq__(self, other):
        return isinstance(other, Expr) and self._node == other._node

    def __hash__(self):
        return hash(self._node)

    def __reduce__(self):  # the tree, not the text: a derivative's text may exceed the limits
        return (Expr, (self._node, self._text))


def parse(text: str) -> Expr:
    """Parse ``text`` of the whitelist grammar (module docstring) into an :class:`Expr`.

    Raises
    ------
    ExprError
        Naming the reason, the 0-based position and the text, e.g.
        ``unknown function 'foo' at position 3 (got 'foo(t)')``.
    """
    if not isinstance(text, str):
        raise ExprError(f"an expression must be a string, not {type(text).__name__}", text)
    if len(text) > MAX_LENGTH:
        raise ExprError(f"expression too long ({len(text)} characters, at most {MAX_LENGTH})", text)
    if not text.strip():
        raise ExprError("empty expression", text)
    node = _Parser(text).parse()
    return Expr(node, text)
