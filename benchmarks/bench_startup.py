"""Start-up cost of the command line: `matrol --help` and `matrol lint` of a small file.

Each is a fresh interpreter process (what a person waits for), timed over several runs;
the median is reported. Heavy libraries (mujoco, cv2, pinocchio, matplotlib) must load
only when a subcommand needs them. Goals: lint under 0.5 s, help under 0.3 s.

Usage: python benchmarks/bench_startup.py [--runs N]
Last line: {"lint_small_s", "help_s"}.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SMALL = """FRAME 1 = [0.5 0 0.8 0.707 0 -0.707 0]'
SPEED 0.5
MOVE 1
GOSUB done
END
LABEL done
RETURN
"""


def _median_s(cmd: list[str], runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=False, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=9)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        small = Path(tmp) / "small.mrl"
        small.write_text(SMALL)
        base = [sys.executable, "-m", "matrol"]
        help_s = _median_s([*base, "--help"], args.runs)
        lint_s = _median_s([*base, "lint", str(small)], args.runs)
    print(f"matrol --help {help_s:.3f} s, matrol lint (small file) {lint_s:.3f} s (medians)")
    print(json.dumps({"lint_small_s": round(lint_s, 3), "help_s": round(help_s, 3)}))


if __name__ == "__main__":
    main()
