"""Record ROS messages into an MCAP file that `ros2 bag info`, `ros2 bag play` and Foxglove open.

The layout rosbag2's MCAP storage writes: profile `ros2`, one channel per topic with message
encoding `cdr` (the bytes rclpy itself serialises) and a `ros2msg` schema named
`pkg/msg/Type` whose text is the type's .msg file followed by every message type it uses,
each after a line of 80 `=` and `MSG: pkg/Type`. Timestamps are nanoseconds of the clock
the caller passes (the graph's: simulated time under `use_sim_time`), so a replay keeps it.

    with McapRecorder('out/mission/mission.mcap') as rec:
        rec.write('/wings/joint_states', msg, t_ns)
"""
from __future__ import annotations

import importlib
import os
import re
import threading
from typing import Dict, List, Tuple

from mcap.writer import CompressionType, Writer
from rclpy.serialization import serialize_message

SEPARATOR = '=' * 80
_BASE = re.compile(r'^(?:sequence<)?([A-Za-z_][\w/]*)')


def type_name(msg_class) -> str:
    """'sensor_msgs/msg/JointState' for sensor_msgs.msg.JointState."""
    pkg, kind = msg_class.__module__.split('.')[:2]
    return f'{pkg}/{kind}/{msg_class.__name__}'


def _msg_file_text(pkg: str, name: str) -> str:
    from ament_index_python.packages import get_package_share_directory
    path = os.path.join(get_package_share_directory(pkg), 'msg', f'{name}.msg')
    with open(path, encoding='utf-8') as f:
        return f.read()


def _nested(msg_class) -> List[Tuple[str, str]]:
    """(pkg, Name) of every message type a field of `msg_class` uses, in field order."""
    out = []
    for ftype in msg_class.get_fields_and_field_types().values():
        m = _BASE.match(ftype)
        if m and '/' in m.group(1):
            pkg, name = m.group(1).split('/')[:2]
            out.append((pkg, name))
    return out


def definition(msg_class) -> str:
    """The ros2msg schema text of `msg_class` (dependencies depth first, each once)."""
    parts = [_msg_file_text(*type_name(msg_class).split('/')[::2])]
    seen = set()

    def visit(cls):
        for pkg, name in _nested(cls):
            if (pkg, name) in seen:
                continue
            seen.add((pkg, name))
            dep = getattr(importlib.import_module(f'{pkg}.msg'), name)
            parts.append(f'{SEPARATOR}\nMSG: {pkg}/{name}\n{_msg_file_text(pkg, name)}')
            visit(dep)
    visit(msg_class)
    return '\n'.join(p.rstrip('\n') for p in parts) + '\n'


class McapRecorder:
    """Thread-safe writer: channels and schemas are registered on a topic's first message."""

    def __init__(self, path: str):
        os.makedirs(os.path.dirname(os.path.abspath(path)) or '.', exist_ok=True)
        self.path = path
        self._file = open(path, 'wb')
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile='ros2', library='tiltwing_common.mcap_record')
        self._schemas: Dict[str, int] = {}
        self._channels: Dict[str, int] = {}
        self._seq: Dict[str, int] = {}
        self._lock = threading.Lock()
        self.count = 0
        self._closed = False

    def _channel(self, topic: str, msg_class) -> int:
        tname = type_name(msg_class)
        if tname not in self._schemas:
            self._schemas[tname] = self._writer.register_schema(
                name=tname, encoding='ros2msg', data=definition(msg_class).encode())
        ch = self._writer.register_channel(topic=topic, message_encoding='cdr',
                                           schema_id=self._schemas[tname])
        self._channels[topic] = ch
        self._seq[topic] = 0
        return ch

    def write(self, topic: str, msg, t_ns: int) -> None:
        """Append `msg` on `topic` (absolute name, e.g. '/sim/odom') at `t_ns` (ns)."""
        data = serialize_message(msg)
        with self._lock:
            if self._closed:
                return
            ch = self._channels.get(topic)
            if ch is None:
                ch = self._channel(topic, type(msg))
            self._seq[topic] += 1
            t = max(int(t_ns), 0)
            self._writer.add_message(channel_id=ch, log_time=t, publish_time=t, data=data,
                                     sequence=self._seq[topic])
            self.count += 1

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._writer.finish()
            self._file.close()

    def __enter__(self) -> 'McapRecorder':
        return self

    def __exit__(self, *exc):
        self.close()
        return False
