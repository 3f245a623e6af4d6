"""Matlab's blank-separated matrix elements, made explicit before parsing.

Inside `[...]` a blank separates elements: `[1 2 3]` has three, `[1 -2]` two and
`[1 - 2]` one (Matlab's rule: a `+` or `-` after a blank and before a non-blank
starts a new element). The grammar is whitespace-blind,
so this pass rewrites the first blank of each separating run into a comma. MatRoL's
word operators are not elements: `[a and b]` is one, `[a not b]` two. A `...`
continuation inside brackets counts as a blank, as in Matlab: `[1 ...` then `2]` is
[1 2] (its comma replaces a blank beside the `...` or at the next line's start). One
character for one keeps every line and column where it was, which the diagnostics
rely on. Strings, comments, `!` lines and parentheses nested in the brackets are
left alone.
"""

from __future__ import annotations

import re

_VALUE_END = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_)]'\".")
_VALUE_START = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_([\"'~.")
_BLANK = " \t\f"
_WORD = re.compile(r"[A-Za-z_][A-Za-z_0-9]*")


def separate_matrix_elements(text: str) -> str:
    """Return `text` with element-separating blanks inside brackets turned into commas."""
    if "[" not in text:
        return text
    out = list(text)
    stack: list[str] = []  # open brackets and parentheses, innermost last
    n = len(text)
    i = 0
    line_start = True  # only blanks seen since the last newline or `;`
    while i < n:
        c = text[i]
        if c == "\n":
            line_start = True
            i += 1
            continue
        if c == "%":  # comment to end of line
            i = _skip_to_eol(text, i)
            continue
        if c == "!" and line_start and not stack:  # a Python escape line
            i = _skip_to_eol(text, i)
            continue
        if c == "." and text.startswith("...", i):  # continuation: rest of line is a comment
            eol = _skip_to_eol(text, i)
            if stack and stack[-1] == "[":
                _separate_across_continuation(text, out, i, eol)
            i = eol
            continue
        if c == '"' or (c == "'" and not _after_value(text, i)):
            i = _skip_string(text, i, c)
            line_start = False
            continue
        if c in _BLANK:
            if stack and stack[-1] == "[":
                j = i
                while j < n and text[j] in _BLANK:
                    j += 1
                if _ends_element(text, i) and j < n and _starts_element(text, j):
                    out[i] = ","
                i = j
                continue
            i += 1
            continue
        line_start = c == ";" and not stack
        if c in "[(":
            stack.append(c)
        elif c in "])" and stack:
            stack.pop()
        i += 1
    return "".join(out)


def _separate_across_continuation(text: str, out: list[str], i: int, eol: int) -> None:
    """The `...` at i ends its line inside brackets: separate the elements around it."""
    before = i
    while before > 0 and text[before - 1] in _BLANK:
        before -= 1
    after = k = eol + 1
    while k < len(text) and text[k] in _BLANK:
        k += 1
    if not (_ends_element(text, before) and k < len(text) and _starts_element(text, k)):
        return
    if k > after:
        out[after] = ","
    elif before < i:
        out[before] = ","


def _skip_to_eol(text: str, i: int) -> int:
    j = text.find("\n", i)
    return len(text) if j < 0 else j


def _skip_string(text: str, i: int, quote: str) -> int:
    j = i + 1
    n = len(text)
    while j < n and text[j] != "\n":
        if quote == '"' and text[j] == "\\":
            j += 2
            continue
        if text[j] == quote:
            if quote == "'" and j + 1 < n and text[j + 1] == "'":
                j += 2  # '' is a quote inside a Matlab string
                continue
            return j + 1
        j += 1
    return j


def _after_value(text: str, i: int) -> bool:
    """Whether the character before position i ends a value (so `'` is a transpose)."""
    return i > 0 and text[i - 1] in _VALUE_END


_WORD_OPERATORS = ("and", "or", "not")


def _word_before(text: str, i: int) -> str:
    j = i
    while j > 0 and (text[j - 1].isalnum() or text[j - 1] == "_"):
        j -= 1
    return text[j:i].lower()


def _ends_element(text: str, i: int) -> bool:
    """Whether the element before position i is complete (a value, not `and`/`or`/`not`)."""
    return _after_value(text, i) and _word_before(text, i) not in _WORD_OPERATORS


def _starts_element(text: str, j: int) -> bool:
    c = text[j]
    if c in "aAoO":  # `and` and `or` continue the element before them
        m = _WORD.match(text, j)
        if m and m.group().lower() in ("and", "or"):
            return False
    if c in "+-":
        nxt = text[j + 1] if j + 1 < len(text) else ""
        return nxt not in _BLANK and nxt not in "=\n"
    if c == "~":
        return not text.startswith("~=", j)
    if c == ".":
        return j + 1 < len(text) and text[j + 1].isdigit()
    return c in _VALUE_START
