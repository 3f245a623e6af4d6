"""A Pygments lexer for MatRoL, registered as the `matrol` lexer (entry point).

Used by the REPL's syntax highlighting and by the CLI's diagnostics. `!` lines are
handed to Pygments' Python lexer, up to a `%` comment.
"""

from __future__ import annotations

import re

from pygments.lexer import RegexLexer, bygroups, using, words
from pygments.lexers.python import PythonLexer
from pygments.token import Comment, Keyword, Name, Number, Operator, Punctuation, String, Text

from matrol.language.parser import KEYWORDS

_FLOW = ("IF", "THEN", "ELSE", "ELSEIF", "ENDIF", "END", "FOR", "TO", "STEP", "NEXT", "REPEAT",
         "UNTIL", "GOTO", "GOSUB", "RETURN", "LABEL", "STOP", "INCLUDE", "GLOBAL", "AND", "OR",
         "NOT")  # fmt: skip
_ROBOT = tuple(sorted(KEYWORDS - set(_FLOW)))


class MatrolLexer(RegexLexer):
    name = "MatRoL"
    aliases = ["matrol", "mrl"]
    filenames = ["*.mrl"]
    mimetypes = ["text/x-matrol"]
    flags = re.MULTILINE | re.IGNORECASE  # keywords are case-insensitive

    tokens = {
        "root": [
            (r"[ \t]+", Text),
            (r"\n", Text),
            (r"%.*?$", Comment.Single),
            (r"\.\.\..*?$", Comment.Single),
            (r"(!)([^%\n]*)(%.*)?$", bygroups(Keyword.Pseudo, using(PythonLexer), Comment.Single)),
            (words(_FLOW, prefix=r"\b", suffix=r"\b"), Keyword),
            (words(_ROBOT, prefix=r"\b", suffix=r"\b"), Keyword.Reserved),
            (r"(?<=[\w)\]'.])'", Operator),
            (r"'([^'\n]|'')*'", String.Single),
            (r'"([^"\n\\]|\\.)*"', String.Double),
            (r"([0-9]+\.?[0-9]*|\.[0-9]+)([eE][-+]?[0-9]+)?", Number),
            (r"[A-Za-z_]\w*", Name),
            (r"==|~=|!=|<=|>=|&&|\|\||\.\*|\./|\.\^|[-+*/^<>~=:]", Operator),
            (r"[()\[\],;.]", Punctuation),
        ]
    }
