"""The node's CPU at 1 kHz (doc/node.md): today's default against issue 19's tree (commit 2d01e59,
the last before the issue's first commit; measure_speed.py extracts it), `clutch-damper
node-bench` on each in turn, ``--rounds`` times.

    .venv/bin/python doc/scripts/measure_node_cpu.py [--rounds 3] [--duration 20] [--against KEY:=VALUE]

``--against integrator.friction_step:=end`` compares the default with the default and that
ROS parameter instead, both on this tree.

node-bench starts the node as a process of its own (`python -m clutch_damper_ros.ros.node`),
so with issue 19's tree on PYTHONPATH it measures that tree's node.  The machines are shared:
read the two within one run, taking turns, not across runs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from statistics import median

sys.path.insert(0, str(Path(__file__).resolve().parent))
from measure_speed import FILING_COMMIT, filing_tree  # noqa: E402


def node_cpu(duration_s: float, env: dict | None, cwd: Path | None, node_params: tuple[str, ...] = ()) -> float:
    """The node's CPU over one node-bench run, as a fraction of one core."""
    with tempfile.TemporaryDirectory() as folder:
        report = Path(folder) / "node_bench.json"
        extra = [arg for param in node_params for arg in ("--node-param", param)]
        subprocess.run([sys.executable, "-m", "clutch_damper_ros.cli", "node-bench", "--duration", str(duration_s),
                        "--json", str(report), *extra], check=True, capture_output=True, env=env, cwd=cwd)
        return float(json.loads(report.read_text())["node_cpu_fraction_of_one_core"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--baseline", default=FILING_COMMIT, metavar="COMMIT",
                        help=f"the tree to compare with (default {FILING_COMMIT}, issue 19's)")
    parser.add_argument("--against", metavar="KEY:=VALUE",
                        help="compare with the default and this ROS parameter instead of the baseline tree")
    args = parser.parse_args()
    if args.against:
        today, other = [], []
        for _ in range(args.rounds):
            today.append(node_cpu(args.duration, None, None))
            other.append(node_cpu(args.duration, None, None, (args.against,)))
        print(f"- node CPU at 1 kHz, J = 10, {args.rounds} × {args.duration:.0f} s taking turns: the default "
              f"{', '.join(f'{100 * c:.1f}' for c in today)} % of one core, with {args.against} "
              f"{', '.join(f'{100 * c:.1f}' for c in other)} %; medians {100 * median(today):.1f} and "
              f"{100 * median(other):.1f} % (×{median(other) / median(today):.2f}).")
        return 0
    tree = filing_tree(args.baseline)
    if tree is None:
        return 1
    filing_env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=str(tree / "numba-cache"))
    today, filing = [], []
    for _ in range(args.rounds):
        today.append(node_cpu(args.duration, None, None))
        filing.append(node_cpu(args.duration, filing_env, tree))
    print(f"- node CPU at 1 kHz, J = 10, {args.rounds} × {args.duration:.0f} s taking turns: the default "
          f"{', '.join(f'{100 * c:.1f}' for c in today)} % of one core, the tree of {args.baseline} "
          f"{', '.join(f'{100 * c:.1f}' for c in filing)} %; medians {100 * median(today):.1f} and "
          f"{100 * median(filing):.1f} % (×{median(today) / median(filing):.2f}).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
