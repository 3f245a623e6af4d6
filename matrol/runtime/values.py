"""MatRoL values and operators, Matlab-flavoured, on numpy.

Scalars are Python ints and floats, vectors 1-D arrays (row and column vectors are
not told apart, so `[1 2 3]'` is `[1 2 3]`), matrices 2-D arrays, strings str.
Frames are 7-vectors [x y z qw qx qy qz]; `F + d` with a 3- or 6-vector d offsets
the frame in base coordinates (matrol.geometry.pose.offset_frame) instead of adding
elementwise. Indexing is 1-based. Truth follows Matlab's IF: all elements nonzero
and not empty.

Compiled expressions (matrol.runtime.compiler) call these through the names in
OPERATORS, which live in every program namespace.
"""

from __future__ import annotations

import math
import numbers
import operator

import numpy as np

from matrol.geometry.pose import offset_frame


class MatrolTypeError(TypeError):
    """A value of the wrong kind for an operation (reported as a MatRoL runtime error)."""


class ProgramAbort(Exception):
    """Raised by the builtin `error(...)`: the program ends with its own message."""


MAX_ELEMENTS = 10_000_000
"""Most elements a range or zeros/ones may make (80 MB): `1:1e9` would take 8 GB and
seconds inside one tick, out of reach of --max-time and Ctrl-C."""


ROUNDOFF = 1e-12
"""An element of a shown vector or matrix below this in magnitude shows as 0."""


def show_value(value: object) -> str:
    """A value as MatRoL writes it (the REPL's answers, the debugger's panes): truth as 1
    or 0, numbers with six significant digits, vectors and matrices as [a b; c d], where
    an element below ROUNDOFF is rounding left over and shows as 0 (HERE at home is
    [0.1 0 1.2 1 0 0 0], not [... -2.77556e-17 ...])."""
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"

    def number(v: float) -> str:
        return f"{float(v) + 0.0:.6g}"  # + 0.0: no "-0"

    if isinstance(value, (int, float, np.number)):
        return number(value)
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf" and value.ndim <= 2:
        rows = np.atleast_2d(np.where(np.abs(value) < ROUNDOFF, 0, value)).tolist()
        return "[" + "; ".join(" ".join(number(v) for v in row) for row in rows) + "]"
    return repr(value)


def check_size(n: float, what: str) -> None:
    if n > MAX_ELEMENTS:
        raise MatrolTypeError(f"{what} would have {n:.3g} elements, more than {MAX_ELEMENTS:,}")


def truth(value: object) -> bool:
    if isinstance(value, np.ndarray):
        return bool(value.size) and bool(np.all(value))
    if isinstance(value, str):
        return bool(value)
    try:
        return bool(value)
    except ValueError as exc:
        raise MatrolTypeError(f"cannot use {type(value).__name__} as a condition") from exc


def _is_pose_offset(a: object, b: object) -> bool:
    return (
        isinstance(a, np.ndarray)
        and isinstance(b, np.ndarray)
        and a.shape == (7,)
        and b.shape in ((3,), (6,))
    )


def add(a: object, b: object) -> object:
    if _is_pose_offset(a, b):
        return offset_frame(a, b)
    return _arith(a, b, np.add)


def sub(a: object, b: object) -> object:
    if _is_pose_offset(a, b):
        return offset_frame(a, -b)
    return _arith(a, b, np.subtract)


def mul(a: object, b: object) -> object:
    """Matlab `*`: matrix product when both sides are arrays, else elementwise."""
    if isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.ndim and b.ndim:
        if a.ndim == 1 and b.ndim == 1:
            if a.shape != b.shape:
                raise MatrolTypeError(f"cannot multiply vectors of {a.size} and {b.size}")
            return float(a @ b)
        try:
            return a @ b
        except ValueError as exc:
            raise MatrolTypeError(f"inner dimensions differ: {a.shape} * {b.shape}") from exc
    return _arith(a, b, np.multiply)


def div(a: object, b: object) -> object:
    return _arith(a, b, np.true_divide)


def power(a: object, b: object) -> object:
    """Matlab `^`: matrix power for a square matrix and an integer, else elementwise."""
    if isinstance(a, np.ndarray) and a.ndim == 2 and a.shape[0] == a.shape[1]:
        if float(b) != int(b):
            raise MatrolTypeError("a matrix power needs an integer exponent")
        return np.linalg.matrix_power(a, int(b))
    return _arith(a, b, np.power)


def elementwise(op: str):
    ufunc = {".*": np.multiply, "./": np.true_divide, ".^": np.power}[op]
    return lambda a, b: _arith(a, b, ufunc)


def _arith(a: object, b: object, ufunc) -> object:
    if isinstance(a, str) or isinstance(b, str):
        raise MatrolTypeError("arithmetic on a string")
    if isinstance(a, numbers.Number) and isinstance(b, numbers.Number):
        if ufunc is np.true_divide and b == 0:
            return float("inf") if a > 0 else float("-inf") if a < 0 else float("nan")
        if isinstance(a, numbers.Integral) and isinstance(b, numbers.Integral):
            result = _int_arith(int(a), int(b), ufunc)
            if result is not None:
                return result
        with np.errstate(all="ignore"):
            result = ufunc(a, b)
        return result.item() if isinstance(result, np.generic) else result
    try:
        with np.errstate(all="ignore"):
            return ufunc(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    except (ValueError, TypeError) as exc:
        if ufunc in (np.add, np.subtract) and _is_frame(a) and np.ndim(b) == 1:
            # `F + d` with d neither 3 (dx dy dz) nor 6 (and roll pitch yaw) values
            raise MatrolTypeError(f"a frame offset takes 3 or 6 values, got {np.size(b)}") from exc
        raise MatrolTypeError(f"sizes do not match: {_shape(a)} and {_shape(b)}") from exc


def _is_frame(a: object) -> bool:
    return isinstance(a, np.ndarray) and a.shape == (7,)


_EXACT_INT = 2**53
"""Largest integer Matlab's doubles hold exactly: integers stay ints up to here."""
_INT_OPS = {np.add: operator.add, np.subtract: operator.sub, np.multiply: operator.mul}


def _int_arith(a: int, b: int, ufunc) -> int | float | None:
    """Integer `+ - * ^` as Matlab's doubles give them: exact while |result| <= 2^53,
    a float beyond (numpy's int64 would silently wrap: 10^20 was 7766279631452241920),
    and a float for a negative power (2^-1 is 0.5; numpy refuses). None: not handled."""
    op = _INT_OPS.get(ufunc)
    if op is not None:
        r = op(a, b)
        return r if -_EXACT_INT <= r <= _EXACT_INT else float(r)
    if ufunc is not np.power:
        return None
    try:
        f = float(a) ** b
    except ZeroDivisionError:  # 0^-n
        return math.inf
    except OverflowError:
        return -math.inf if a < 0 and b % 2 else math.inf
    return a**b if b >= 0 and abs(f) <= _EXACT_INT else f


def _shape(x: object) -> str:
    return "x".join(map(str, np.shape(x))) or "scalar"


def negate(a: object) -> object:
    if isinstance(a, str):
        raise MatrolTypeError("cannot negate a string")
    return -a


def logical_not(a: object) -> object:
    if isinstance(a, np.ndarray):
        return np.logical_not(a)
    return not truth(a)


def transpose(a: object) -> object:
    if isinstance(a, np.ndarray) and a.ndim == 2:
        return a.T
    return a


def matrix(rows: tuple[tuple[object, ...], ...]) -> np.ndarray:
    """`[a b; c d]`: each row concatenated horizontally, the rows vertically."""
    if not rows:
        return np.zeros(0)
    built = []
    for row in rows:
        parts = []
        for item in row:
            if isinstance(item, str):
                raise MatrolTypeError("a string inside [ ]")
            parts.append(np.atleast_1d(np.asarray(item, dtype=float)))
        if any(p.ndim > 1 for p in parts):
            built.append(np.hstack([np.atleast_2d(p) for p in parts]))
        else:
            built.append(np.concatenate(parts))
    if len(built) == 1:
        return built[0]
    if all(r.ndim == 1 and r.size == 1 for r in built):
        return np.concatenate(built)  # a column vector is a vector
    try:
        return np.vstack(built)
    except ValueError as exc:
        raise MatrolTypeError("rows of different lengths in [ ]") from exc


def colon(start: object, step: object, stop: object) -> np.ndarray:
    """`start:step:stop`, inclusive of stop as in Matlab."""
    a, s, b = float(start), float(step), float(stop)
    if s == 0 or (b - a) / s < 0:
        return np.zeros(0)
    count = np.floor((b - a) / s + 1e-10) + 1
    check_size(count, f"the range {a:g}:{s:g}:{b:g}")
    n = int(count)
    values = a + s * np.arange(n)
    if all(float(x).is_integer() for x in (a, s)):
        return values.astype(int)
    return values


def _index(i: object, size: int) -> object:
    """1-based MatRoL index (a number, vector or range) -> 0-based numpy index."""
    if isinstance(i, np.ndarray):
        if i.dtype == bool:
            return i
        k = i.astype(int)
        if np.any(k != i) or np.any(k < 1) or np.any(k > size):
            raise IndexError(f"index out of range 1..{size}")
        return k - 1
    if isinstance(i, (str, bool)) or not isinstance(i, numbers.Real):
        raise MatrolTypeError(f"an index must be a number, got {type(i).__name__}")
    k = int(i)
    if k != i:
        raise IndexError(f"index {i} is not an integer")
    if not 1 <= k <= size:
        raise IndexError(f"index {k} out of range 1..{size}")
    return k - 1


def index(value: object, args: tuple) -> object:
    was_string = isinstance(value, str)
    if was_string:
        value = np.array(list(value))
    if not isinstance(value, (np.ndarray, list, tuple)):
        if isinstance(value, numbers.Number) and len(args) == 1 and _index(args[0], 1) == 0:
            return value  # a scalar is a 1x1 matrix
        raise MatrolTypeError(
            f"a {type(value).__name__} can be neither called nor indexed: it is not a "
            "function, a vector or a matrix"
        )
    arr = np.asarray(value)
    if len(args) == 1:
        flat = arr.ravel(order="F")
        result = flat[_index(args[0], flat.size)]
    elif len(args) == 2 and arr.ndim == 2:
        result = arr[_index(args[0], arr.shape[0]), _index(args[1], arr.shape[1])]
    else:
        raise MatrolTypeError(f"{len(args)} indices for a {arr.ndim}-D value")
    if was_string and isinstance(result, np.ndarray):
        return "".join(result.tolist())  # s(2:3) is a string, as in Matlab
    return result.item() if isinstance(result, np.generic) else result


def call(func: object, args: tuple) -> object:
    """`f(a, b)`: a call when f is callable, else 1-based indexing. numpy's floating-point
    warnings are silenced as for the operators: sqrt(-1) is NaN, log(0) is -Inf."""
    if callable(func):
        with np.errstate(all="ignore"):
            return func(*args)
    return index(func, args)


def assign_index(value: object, args: tuple, item: object) -> np.ndarray:
    """`v(i) = x`, growing nothing: the index must exist."""
    arr = np.array(value, dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if len(args) == 1:
        flat = arr.reshape(-1, order="F")
        flat[_index(args[0], flat.size)] = item
        return flat.reshape(arr.shape, order="F")
    if len(args) == 2 and arr.ndim == 2:
        arr[_index(args[0], arr.shape[0]), _index(args[1], arr.shape[1])] = item
        return arr
    raise MatrolTypeError(f"{len(args)} indices for a {arr.ndim}-D value")


OPERATORS: dict[str, object] = {
    "__m_truth": truth,
    "__m_add": add,
    "__m_sub": sub,
    "__m_mul": mul,
    "__m_div": div,
    "__m_pow": power,
    "__m_emul": elementwise(".*"),
    "__m_ediv": elementwise("./"),
    "__m_epow": elementwise(".^"),
    "__m_neg": negate,
    "__m_not": logical_not,
    "__m_t": transpose,
    "__m_mat": matrix,
    "__m_colon": colon,
    "__m_call": call,
}


def to_json(value: object) -> object:
    """A program value as JSON (numbers, lists, strings; anything else as its repr)."""
    if isinstance(value, np.ndarray):
        return [to_json(v) for v in value.tolist()] if value.ndim else to_json(value.item())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        f = float(value)
        return f if np.isfinite(f) else str(f)
    if isinstance(value, (str, type(None))):
        return value
    if isinstance(value, (list, tuple)):
        return [to_json(v) for v in value]
    return repr(value)
