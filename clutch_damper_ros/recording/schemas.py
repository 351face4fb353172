"""MCAP schemas of the recorded message types, as rosbag2 on Jazzy writes them (no ROS import).

Each definition is the type's own ``.msg`` text followed by every type it depends on, each after a
line of 80 '=' and ``MSG: pkg/Type`` (encoding ``ros2msg``); the hash is the type's RIHS01
type-description hash, as rosbag2 puts it in ``metadata.yaml``.  test/recording/test_schemas.py
checks both against an independent generator (rosbags); the definitions are the .msg texts
without comments, as rosbags writes them.
"""

from __future__ import annotations

DEFINITIONS: dict[str, str] = {
    'geometry_msgs/msg/WrenchStamped': (
        'std_msgs/Header header\n'
        'geometry_msgs/Wrench wrench\n'
        '================================================================================\n'
        'MSG: std_msgs/Header\n'
        'builtin_interfaces/Time stamp\n'
        'string frame_id\n'
        '================================================================================\n'
        'MSG: builtin_interfaces/Time\n'
        'int32 sec\n'
        'uint32 nanosec\n'
        '================================================================================\n'
        'MSG: geometry_msgs/Wrench\n'
        'geometry_msgs/Vector3 force\n'
        'geometry_msgs/Vector3 torque\n'
        '================================================================================\n'
        'MSG: geometry_msgs/Vector3\n'
        'float64 x\n'
        'float64 y\n'
        'float64 z\n'
    ),
    'sensor_msgs/msg/JointState': (
        'std_msgs/Header header\n'
        'string[] name\n'
        'float64[] position\n'
        'float64[] velocity\n'
        'float64[] effort\n'
        '================================================================================\n'
        'MSG: std_msgs/Header\n'
        'builtin_interfaces/Time stamp\n'
        'string frame_id\n'
        '================================================================================\n'
        'MSG: builtin_interfaces/Time\n'
        'int32 sec\n'
        'uint32 nanosec\n'
    ),
    'rosgraph_msgs/msg/Clock': (
        'builtin_interfaces/Time clock\n'
        '================================================================================\n'
        'MSG: builtin_interfaces/Time\n'
        'int32 sec\n'
        'uint32 nanosec\n'
    ),
    'diagnostic_msgs/msg/DiagnosticArray': (
        'std_msgs/Header header\n'
        'diagnostic_msgs/DiagnosticStatus[] status\n'
        '================================================================================\n'
        'MSG: std_msgs/Header\n'
        'builtin_interfaces/Time stamp\n'
        'string frame_id\n'
        '================================================================================\n'
        'MSG: builtin_interfaces/Time\n'
        'int32 sec\n'
        'uint32 nanosec\n'
        '================================================================================\n'
        'MSG: diagnostic_msgs/DiagnosticStatus\n'
        'byte OK=0\n'
        'byte WARN=1\n'
        'byte ERROR=2\n'
        'byte STALE=3\n'
        'byte level\n'
        'string name\n'
        'string message\n'
        'string hardware_id\n'
        'diagnostic_msgs/KeyValue[] values\n'
        '================================================================================\n'
        'MSG: diagnostic_msgs/KeyValue\n'
        'string key\n'
        'string value\n'
    ),
    'diagnostic_msgs/msg/DiagnosticStatus': (
        'byte OK=0\n'
        'byte WARN=1\n'
        'byte ERROR=2\n'
        'byte STALE=3\n'
        'byte level\n'
        'string name\n'
        'string message\n'
        'string hardware_id\n'
        'diagnostic_msgs/KeyValue[] values\n'
        '================================================================================\n'
        'MSG: diagnostic_msgs/KeyValue\n'
        'string key\n'
        'string value\n'
    ),
    'std_msgs/msg/Float64': (
        'float64 data\n'
    ),
    'std_msgs/msg/Int32': (
        'int32 data\n'
    ),
    'std_msgs/msg/String': (
        'string data\n'
    ),
}

TYPE_HASHES: dict[str, str] = {
    'geometry_msgs/msg/WrenchStamped':
        'RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77',
    'sensor_msgs/msg/JointState':
        'RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e',
    'rosgraph_msgs/msg/Clock':
        'RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564',
    'diagnostic_msgs/msg/DiagnosticArray':
        'RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e',
    'diagnostic_msgs/msg/DiagnosticStatus':
        'RIHS01_b0e3e692ea2d54a8af2f4ef1930e81556a2db55216b771f8a7d2724ed47bf0e4',
    'std_msgs/msg/Float64':
        'RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a',
    'std_msgs/msg/Int32':
        'RIHS01_b6578ded3c58c626cfe8d1a6fb6e04f706f97e9f03d2727c9ff4e74b1cef0deb',
    'std_msgs/msg/String':
        'RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18',
}
