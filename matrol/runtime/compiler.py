"""MatRoL expressions -> Python code objects, evaluated in the program's namespace.

An expression is translated once, when the program is loaded, into Python source
that calls the operators of matrol.runtime.values (`a + b` becomes
`__m_add(a, b)`), then compiled. Evaluating it each tick is one `eval` in the
namespace the `!` escapes share, so MatRoL variables and Python names are one.
"""

from __future__ import annotations

from types import CodeType

from matrol.language import ast

_BINARY = {
    "+": "__m_add",
    "-": "__m_sub",
    "*": "__m_mul",
    "/": "__m_div",
    "^": "__m_pow",
    ".*": "__m_emul",
    "./": "__m_ediv",
    ".^": "__m_epow",
}
_COMPARE = {"==": "==", "~=": "!=", "<": "<", "<=": "<=", ">": ">", ">=": ">="}

MATLAB_NAMES = frozenset({"max", "min", "abs", "sum", "round"})
"""Called from MatRoL these mean what they mean in Matlab (runtime.builtins.MATLAB_FUNCTIONS)."""

FRAME_FN = "__m_frame"
HERE_FN = "__m_here"


def to_python(expr: ast.Expr) -> str:
    """The Python source of a MatRoL expression."""
    match expr:
        case ast.Number(value=value, is_int=is_int):
            return repr(int(value)) if is_int else repr(value)
        case ast.String(value=value):
            return repr(value)
        case ast.Name(id=name):
            return name
        case ast.Here():
            return f"{HERE_FN}()"
        case ast.FrameRef(number=number):
            return f"{FRAME_FN}({number})"
        case ast.Matrix(rows=rows):
            inner = ", ".join("(" + "".join(to_python(e) + ", " for e in row) + ")" for row in rows)
            return f"__m_mat(({inner}{',' if len(rows) == 1 else ''}))"
        case ast.Unary(op="-", operand=operand):
            return f"__m_neg({to_python(operand)})"
        case ast.Unary(op="+", operand=operand):
            return f"(+{to_python(operand)})"
        case ast.Unary(op="not", operand=operand):
            return f"__m_not({to_python(operand)})"
        case ast.Binary(op=op, left=left, right=right) if op in _BINARY:
            return f"{_BINARY[op]}({to_python(left)}, {to_python(right)})"
        case ast.Binary(op=op, left=left, right=right):
            return f"({to_python(left)} {_COMPARE[op]} {to_python(right)})"
        case ast.Logical(op=op, left=left, right=right):
            return f"(__m_truth({to_python(left)}) {op} __m_truth({to_python(right)}))"
        case ast.Range(start=start, step=step, stop=stop):
            step_src = to_python(step) if step is not None else "1"
            return f"__m_colon({to_python(start)}, {step_src}, {to_python(stop)})"
        case ast.Transpose(operand=operand):
            return f"__m_t({to_python(operand)})"
        case ast.Call(func=ast.Name(id=name), args=args) if name in MATLAB_NAMES:
            inner = "".join(to_python(a) + ", " for a in args)
            return f"__m_fn_{name}({inner})"
        case ast.Call(func=func, args=args):
            inner = "".join(to_python(a) + ", " for a in args)
            return f"__m_call({to_python(func)}, ({inner}))"
        case ast.Attribute(obj=obj, name=name):
            return f"({to_python(obj)}).{name}"
    raise TypeError(f"not an expression node: {expr!r}")


def compile_expr(expr: ast.Expr) -> CodeType:
    """A code object for `eval` (the filename carries the span for tracebacks)."""
    return compile(to_python(expr), f"<matrol {expr.span}>", "eval")
