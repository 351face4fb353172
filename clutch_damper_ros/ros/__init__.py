"""ROS 2 adapters around the model core: the damper node, its messages and its input gate."""
