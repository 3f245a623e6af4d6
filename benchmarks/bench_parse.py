"""Parse + lint time of a generated 10,000-line MatRoL program. Goal: under 1 s.

The program is a realistic mix: a main part that defines frames and calls every
subroutine, then subroutines with moves, offsets, FOR and REPEAT loops, IF blocks,
one-line IFs and `!` escapes (plus comments). parse and lint (check_reach=False) are
timed (CPU time, best of --repeat runs) in a warm process (the grammar is loaded once, reported
apart); lint with the inverse-kinematics reach checks is timed once, model load included.

Usage: python benchmarks/bench_parse.py [--lines N] [--repeat K]
Last line: {"lines", "parse_lint_s", "parse_s", "lint_s", "lint_reach_s", "grammar_load_s"}.
"""

from __future__ import annotations

import argparse
import json
import time

from matrol.language.lint import lint
from matrol.language.parser import parse

_SUBROUTINE = """\
% ______________________________________
LABEL task{k}
% ______________________________________
SPEED 0.{s};                      % approach speed
ACC 0.5
TRAJECTORY cartesian, trapezoid
FRAME {f} = [0.{x} -0.1 0.9 0.707 0 -0.707 0]';
APPRO {f} + [0.05 0 0 0 0 0], 0.1
MOVE {f}
FOR i = 1 TO 3 STEP 1
    MOVE {f} + [0 0.0{s} -0.01*i]
    IF i == 2 THEN GRIP 0 ELSE GRIP 1
NEXT i
count{k} = 0
REPEAT
    ! err{k}, ok = step_servo(atk_pos, atk_rot, {k})  % Python escape
    ! if err{k} > 0.01:
    !     count{k} += 1
    count{k} = count{k} + 1;
UNTIL (err{k} < 0.005) && (count{k} >= 2) || ~ok
IF count{k} > 10 THEN
    DELAY 0.{s}
ELSEIF count{k} > 5 THEN
    TDEPART [0 0 -0.1]
ELSE
    FORCE 1, [0 0 -5 0 0 0]; FORCE 0
ENDIF
v{k} = [1 -2 3]' .* [0.5; 0.5; 0.5] + norm([1, 2; 3, 4] ^ 2)
RETURN
"""


def program(lines: int) -> str:
    """A program of about `lines` lines (never fewer)."""
    per_sub = _SUBROUTINE.count("\n") + 1  # plus its GOSUB line in the main part
    n = max(1, -(-(lines - 8) // per_sub))
    head = [
        "% generated benchmark program",
        "GLOBAL atk_pos atk_rot",
        "FRAME 1 = [0.0, 0.0, 1.1, 0.707, 0, 0.707, 0]';",
        "FRAME 2 = [-0.393,0.0,0.85,0.707,0,0.707,0]';",
        "! atks('A'); % track pattern A",
        "MOVE 1",
    ]
    calls = [f"GOSUB task{k}" for k in range(n)]
    subs = [_SUBROUTINE.format(k=k, f=10 + k, s=1 + k % 9, x=k % 5) for k in range(n)]
    return "\n".join(head + calls + ["STOP"]) + "\n" + "".join(subs) + "END\n"


def _best(fn, repeat: int) -> float:
    """Least CPU time of `repeat` runs: parsing is single-threaded, so on an idle machine
    this is the wall time, and other load on a shared machine does not inflate it."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def main() -> None:
    cli = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    cli.add_argument("--lines", type=int, default=10_000)
    cli.add_argument("--repeat", type=int, default=3)
    args = cli.parse_args()

    source = program(args.lines)
    n_lines = source.count("\n")
    t0 = time.process_time()
    parse("MOVE 1\n", "warmup.mrl")  # grammar load, once per process
    grammar_s = time.process_time() - t0

    prog = parse(source, "bench.mrl")
    diags = lint(prog, check_reach=False)
    assert not [d for d in diags if d.is_error], diags[:3]
    parse_s = _best(lambda: parse(source, "bench.mrl"), args.repeat)
    lint_s = _best(lambda: lint(prog, check_reach=False), args.repeat)
    total_s = _best(lambda: lint(parse(source, "bench.mrl"), check_reach=False), args.repeat)
    reach_s = _best(lambda: lint(prog, check_reach=True), 1)  # includes model load, IK

    print(
        f"{n_lines} lines: parse {parse_s:.3f} s + lint {lint_s:.3f} s = {total_s:.3f} s "
        f"(goal < 1 s); with reach checks lint {reach_s:.3f} s; grammar load {grammar_s:.3f} s"
    )
    print(
        json.dumps(
            {
                "lines": n_lines,
                "parse_lint_s": round(total_s, 4),
                "parse_s": round(parse_s, 4),
                "lint_s": round(lint_s, 4),
                "lint_reach_s": round(reach_s, 4),
                "grammar_load_s": round(grammar_s, 4),
            }
        )
    )


if __name__ == "__main__":
    main()
