"""Matlab's blank-separated matrix elements, made explicit before parsing.

Inside `[...]` a blank separates elements: `[1 2 3]` has three, `[1 -2]` two and
`[1 - 2]` one (Matlab's rule: a `+` or `-` after a blank and before a non-blank
starts a new element). The grammar is whitespace-blind,
so this pass rewrites the first blank of each separating run into a comma. One
character for one keeps every line and column where it was, which the diagnostics
rely on. Strings, comments, `!` lines and parentheses nested in the brackets are
left alone.
"""

from __future__ import annotations

_VALUE_END = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_)]'\".")
_VALUE_START = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_([\"'~.")
_BLANK = " \t\f"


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
            i = _skip_to_eol(text, i)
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
                if _after_value(text, i) and j < n and _starts_element(text, j):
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


def _starts_element(text: str, j: int) -> bool:
    c = text[j]
    if c in "+-":
        nxt = text[j + 1] if j + 1 < len(text) else ""
        return nxt not in _BLANK and nxt not in "=\n"
    if c == "~":
        return not text.startswith("~=", j)
    if c == ".":
        return j + 1 < len(text) and text[j + 1].isdigit()
    return c in _VALUE_START
