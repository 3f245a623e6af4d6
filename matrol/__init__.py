"""matrol: a MatRoL robot-language interpreter and command line.

Layers, each importing only those below it: language -> runtime -> motion -> robots,
with vision beside them and the CLI on top (docs/architecture.md).
"""

__version__ = "0.1.0"
