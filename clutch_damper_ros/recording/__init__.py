"""Recording and replay: rosbag2 bag folders of MCAP files, written without rosbag2 (issue 4).

Layers: `cdr` (message bytes), `mcap_file` (one crash-tolerant MCAP file), `bag` (the
rosbag2 folder: metadata.yaml, rotation, reading, repair), `recorder` (the run's topics,
written from a background thread), `replay` (publish, re-simulate, info).
"""

from .bag import BagError

__all__ = ["BagError"]
