"""The node's live Rerun view saved beside its bag, and the same view from the bag."""

from __future__ import annotations

import math
import signal
import subprocess
import sys

import numpy as np
from std_msgs.msg import Float64, Int32
from std_srvs.srv import SetBool

from test.ros.conftest import spin_until
from test.visual.rrd import entities, rerun_cli, series, table, verify
from test.visual.test_rerun_view import VIEW_ENTITIES


def test_the_live_view_is_saved_beside_the_bag_and_a_replay_of_the_bag_gives_the_same_view(probe, start_node,
                                                                                           tmp_path):
    node = start_node("real_time_factor:=1.0", "record.enabled:=true", f"record.path:={tmp_path}", "rerun:=save",
                      "start_paused:=true")
    probe.connect()
    probe.call(probe.pause, SetBool.Request(data=False))
    probe.engine.publish(Float64(data=70.0))
    spin_until(probe.node, lambda: False, 0.8)
    probe.engine.publish(Float64(data=math.nan))
    probe.gear.publish(Int32(data=4))
    spin_until(probe.node, lambda: len(probe.diagnostics) >= 2 and len(probe.torque) > 2200, 20.0)
    assert node.stop(signal.SIGINT) == 0
    out = node.output()
    bag = next(p for p in tmp_path.iterdir() if p.is_dir())
    rrd = bag.with_name(bag.name + ".rrd")
    assert f"rerun view (save): {rrd}" in out

    verify(rrd)
    live = table(rrd)
    assert VIEW_ENTITIES | {"/events"} <= entities(live)
    times, torque = series(live, "/torque:Scalars:scalars")
    received = {round(m.header.stamp.sec * 1e6 + m.header.stamp.nanosec * 1e-3): m.wrench.torque.z
                for m in probe.torque}
    common = [(v, received[round(t * 1e6)]) for t, v in zip(times, torque) if round(t * 1e6) in received]
    assert len(common) > 2000 and all(a == b for a, b in common)  # what was published is what is shown
    _, gear = series(live, "/status/gear:Scalars:scalars")
    assert 3.0 in gear
    _, rejected = series(live, "/status/rejected_inputs:Scalars:scalars")
    assert rejected[-1] >= 1.0
    import rerun as rr

    with rr.server.Server(datasets={"run": [str(rrd)]}) as server:
        client = server.client()
        wall = client.get_dataset("run").reader(index="wall_time").to_arrow_table()
    assert wall.num_rows > 2000  # the wall clock timeline, live only

    done = subprocess.run([sys.executable, "-m", "clutch_damper_ros.cli", "replay", str(bag), "--rerun", "save",
                           "--out", str(tmp_path / "replayed")], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    replayed = table(tmp_path / "replayed" / "run.rrd")
    assert entities(replayed) == entities(live)
    t_bag, torque_bag = series(replayed, "/torque:Scalars:scalars")
    assert np.array_equal(t_bag, times) and np.array_equal(torque_bag, torque)

    check = subprocess.run([rerun_cli(), "mcap", "check", str(next(bag.glob("*.mcap")))], capture_output=True,
                           text=True, timeout=120)
    assert check.returncode == 0 and "/damper/torque" in check.stdout  # Rerun's own MCAP reader opens the bag
