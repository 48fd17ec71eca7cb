"""Readable expressions: a scalar CasADi SX expression as plain text or LaTeX, its additive
terms, and the check of a declared TeX symbol."""

from __future__ import annotations

import casadi as ca

_BINARY = {ca.OP_ADD: "+", ca.OP_SUB: "-", ca.OP_MUL: "*", ca.OP_DIV: "/"}
_UNARY = {ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_TAN: "tan", ca.OP_EXP: "exp",
          ca.OP_LOG: "log", ca.OP_SQRT: "sqrt", ca.OP_TANH: "tanh", ca.OP_ATAN: "atan"}
_TEX_SYMBOLS = {"theta": r"\theta", "psi": r"\psi"}


def _tex_ok(tex: str) -> bool:
    depth = 0
    for ch in tex:
        depth += {"{": 1, "}": -1}.get(ch, 0)
        if depth < 0:
            return False
    return depth == 0 and not any(ch in tex for ch in "&%#")


def _terms(expr) -> list:
    """The additive terms of a scalar SX expression (a − b gives a and −b)."""
    op = expr.op() if not (expr.is_symbolic() or expr.is_constant()) else None
    if op == ca.OP_ADD:
        return _terms(expr.dep(0)) + _terms(expr.dep(1))
    if op == ca.OP_SUB:
        return _terms(expr.dep(0)) + [-t for t in _terms(expr.dep(1))]
    if op == ca.OP_NEG:
        return [-t for t in _terms(expr.dep(0))]
    return [expr] if not (expr.is_constant() and float(expr) == 0) else []


def to_text(expr, tex: bool = False) -> str:
    """A scalar SX expression as plain text (``-u*|u|``) or LaTeX (``-u\\lvert u\\rvert``)."""
    return _render(ca.SX(expr), tex, 0)


def _render(e, tex: bool, parent: int) -> str:
    # precedence: 1 sum, 2 product, 3 unary minus / atom
    if e.is_symbolic():
        name = e.name()
        if tex:
            if name.endswith("_d_dot"):
                base = name[:-6]
                return rf"\dot{{{_TEX_SYMBOLS.get(base, base)}}}_d"
            return _TEX_SYMBOLS.get(name, name)
        return name
    if e.is_constant():
        v = float(e)
        s = f"{v:g}"
        return f"({s})" if v < 0 and parent else s
    op = e.op()
    if op == ca.OP_NEG:
        out = "-" + _render(e.dep(0), tex, 2)
        return f"({out})" if parent >= 2 else out
    if op in (ca.OP_ADD, ca.OP_SUB):
        a, b = _render(e.dep(0), tex, 1), _render(e.dep(1), tex, 2 if op == ca.OP_SUB else 1)
        out = f"{a} {_BINARY[op]} {b}"
        return f"({out})" if parent >= 2 else out
    if op == ca.OP_MUL:
        a, b = _render(e.dep(0), tex, 2), _render(e.dep(1), tex, 2)
        out = f"{a} {b}" if tex else f"{a}*{b}"
        return f"({out})" if parent >= 3 else out
    if op == ca.OP_DIV:
        if tex:
            a, b = _render(e.dep(0), tex, 0), _render(e.dep(1), tex, 0)
            return rf"\frac{{{a}}}{{{b}}}"
        a, b = _render(e.dep(0), tex, 2), _render(e.dep(1), tex, 3)
        out = f"{a}/{b}"
        return f"({out})" if parent >= 3 else out
    if op == ca.OP_FABS:
        inner = _render(e.dep(0), tex, 0)
        return rf"\lvert {inner}\rvert" if tex else f"|{inner}|"
    if op == ca.OP_SQ:
        inner = _render(e.dep(0), tex, 3)
        return f"{inner}^2"
    if op in (ca.OP_POW, ca.OP_CONSTPOW):
        a, b = _render(e.dep(0), tex, 3), _render(e.dep(1), tex, 3)
        return f"{a}^{{{b}}}" if tex else f"{a}^{b}"
    if op in _UNARY:
        inner = _render(e.dep(0), tex, 0)
        if tex:
            return rf"\{_UNARY[op]}({inner})" if _UNARY[op] != "sqrt" else rf"\sqrt{{{inner}}}"
        return f"{_UNARY[op]}({inner})"
    return str(e)
