"""The MatRoL language: AST, parser, diagnostics and lint.

`parse` and `lint_source` are re-exported, imported on first use so that reading the
AST (`matrol.language.ast`) does not load Lark or numpy. The function `lint` is not:
`matrol.language.lint` is its module's name.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matrol.language.lint import lint_source
    from matrol.language.parser import parse

__all__ = ["lint_source", "parse"]


def __getattr__(name: str):
    if name == "parse":
        from matrol.language.parser import parse

        return parse
    if name == "lint_source":
        from matrol.language.lint import lint_source

        return lint_source
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
