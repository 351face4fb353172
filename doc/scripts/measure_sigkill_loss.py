"""How much bag time a SIGKILL loses (doc/recording.md): the node recording at real_time_factor 0
and 1, killed once a subscriber has seen ``--at`` seconds of simulated time, the bag repaired,
its last /damper/torque stamp against the last one seen.  Today's tree against ``--before``
(default 1daebd5, the tree before chunks were bounded by bag time), taking turns.

    .venv/bin/python doc/scripts/measure_sigkill_loss.py [--rounds 3] [--at 4]

The subscriber may trail the node by a few ticks, so a loss is a lower bound by that much.
"""

from __future__ import annotations

import argparse
import io
import os
import signal
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))


def tree_at(commit: str) -> Path:
    from clutch_damper_ros import cache_dir

    tree = cache_dir() / f"tree-{commit}"
    if not (tree / "clutch_damper_ros").is_dir():
        archive = subprocess.run(["git", "-C", str(REPO), "archive", commit, "clutch_damper_ros", "config"],
                                 check=True, capture_output=True).stdout
        tree.mkdir(parents=True, exist_ok=True)
        with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
            tar.extractall(tree, filter="data")
    return tree


def loss_s(rclpy, cwd: Path, rtf: float, at_s: float) -> tuple[float, float]:
    """(bag seconds lost, last stamp seen) of one run killed at ``at_s`` of simulated time."""
    from geometry_msgs.msg import WrenchStamped

    from clutch_damper_ros.recording import cdr
    from clutch_damper_ros.recording.bag import read_bag, repair_bag

    with tempfile.TemporaryDirectory() as folder:
        env = {**os.environ, "PYTHONPATH": str(cwd)}
        node = subprocess.Popen([sys.executable, "-m", "clutch_damper_ros.ros.node", "--ros-args", "-p",
                                 f"real_time_factor:={rtf}", "-p", "record.enabled:=true", "-p",
                                 f"record.path:={folder}"], cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        watcher = rclpy.create_node("sigkill_watcher")
        seen: list[float] = []
        watcher.create_subscription(WrenchStamped, "damper/torque",
                                    lambda m: seen.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9), 10)
        deadline = time.monotonic() + 120.0
        while (not seen or seen[-1] < at_s) and time.monotonic() < deadline:
            rclpy.spin_once(watcher, timeout_sec=0.01)
        node.send_signal(signal.SIGKILL)
        node.wait()
        watcher.destroy_node()
        bag = next(p for p in Path(folder).iterdir() if p.is_dir())
        repair_bag(bag)
        stamps = [cdr.decode_wrench_stamped(m.data)[0] * 1e-9 for m in read_bag(bag, {"/damper/torque"})]
        last = stamps[-1] if stamps else 0.0
        return seen[-1] - last, seen[-1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--at", type=float, default=4.0, help="simulated seconds seen before the kill")
    parser.add_argument("--before", default="1daebd5")
    args = parser.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy

    rclpy.init()
    trees = {"before": tree_at(args.before), "today": REPO}
    losses: dict[tuple[str, float], list[float]] = {}
    for _ in range(args.rounds):
        for rtf in (0.0, 1.0):
            for name, tree in trees.items():
                lost, _ = loss_s(rclpy, tree, rtf, args.at)
                losses.setdefault((name, rtf), []).append(lost)
    rclpy.shutdown()
    print(f"bag seconds a SIGKILL lost, killed at {args.at:g} s simulated ({args.rounds} runs each)")
    print("| tree | real_time_factor | lost [s], each run | most |")
    print("|---|---|---|---|")
    for (name, rtf), values in sorted(losses.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        label = f"{name} ({args.before})" if name == "before" else name
        print(f"| {label} | {rtf:g} | {', '.join(f'{v:.3f}' for v in values)} | {max(values):.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
