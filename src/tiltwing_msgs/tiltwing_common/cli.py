"""A small stand-in for `ros2 topic pub/echo` and `ros2 service call` (wheel world).

The PyPI Jazzy wheels carry no `ros2` command; these give the same operations with the
same YAML message syntax:

    python -m tiltwing_common.cli pub actuators/motor_command std_msgs/msg/Float64MultiArray "{data: [0.9, 0.9]}"
    python -m tiltwing_common.cli echo sim/wing_wrench/left geometry_msgs/msg/WrenchStamped --count 3
    python -m tiltwing_common.cli call mode_manager/set_mode tiltwing_msgs/srv/SetMode "{mode: 1}"
    python -m tiltwing_common.cli call dihedral_servo/set_parameters rcl_interfaces/srv/SetParameters \
        "{parameters: [{name: servo.variant, value: {type: 4, string_value: paper}}]}"   # ros2 param set
"""
import argparse
import importlib
import sys
import time

import yaml


def load_type(name: str):
    """'pkg/msg/Type' or 'pkg/srv/Type' -> the Python class."""
    parts = name.split('/')
    if len(parts) != 3 or parts[1] not in ('msg', 'srv'):
        raise SystemExit(f"type {name!r} must look like 'pkg/msg/Type' or 'pkg/srv/Type'")
    try:
        return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])
    except (ImportError, AttributeError):
        raise SystemExit(f'unknown type {name!r}') from None


def fill(msg, values):
    """Set the fields of `msg` from a dict (nested dicts for nested messages, lists of dicts for
    sequences of messages)."""
    if values is None:
        return msg
    if not isinstance(values, dict):
        raise SystemExit(f'expected a mapping of fields for {type(msg).__name__}, got {values!r}')
    fields = msg.get_fields_and_field_types()
    slots = dict(zip(fields, msg.SLOT_TYPES))
    for key, value in values.items():
        if key not in fields:
            raise SystemExit(f"{type(msg).__name__} has no field '{key}' (fields: {', '.join(fields)})")
        current = getattr(msg, key)
        element = _message_class(getattr(slots[key], 'value_type', None))
        if hasattr(current, 'get_fields_and_field_types'):
            fill(current, value)
        elif element is not None:
            # a sequence or array of messages (e.g. SetParameters' parameters): a list of mappings
            if not isinstance(value, list):
                raise SystemExit(f'{type(msg).__name__}.{key}: expected a list of {element.__name__}, got {value!r}')
            setattr(msg, key, [fill(element(), v) for v in value])
        else:
            setattr(msg, key, value)
    return msg


def _message_class(slot_type):
    """The Python class of a nested message type (rosidl NamespacedType), else None."""
    from rosidl_parser.definition import NamespacedType
    if not isinstance(slot_type, NamespacedType):
        return None
    return getattr(importlib.import_module('.'.join(slot_type.namespaces)), slot_type.name)


def to_dict(msg):
    if hasattr(msg, 'get_fields_and_field_types'):
        return {k: to_dict(getattr(msg, k)) for k in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ == 'ndarray' or hasattr(msg, 'tolist'):
        return [to_dict(x) for x in list(msg)]
    return msg


def _echo_qos(node, a, qos, QoSProfile):
    """Match the publishers' reliability and durability, as ros2 topic echo does."""
    import rclpy
    deadline = time.monotonic() + 2.0
    infos = []
    while not infos and time.monotonic() < deadline:
        infos = node.get_publishers_info_by_topic(node.resolve_topic_name(a.topic))
        rclpy.spin_once(node, timeout_sec=0.05)
    if not infos:
        return qos.COMMAND if a.reliable else qos.SENSOR
    p = infos[0].qos_profile
    return QoSProfile(depth=10, reliability=p.reliability, durability=p.durability)


def main(argv=None) -> int:
    from .runtime import localhost_by_default
    localhost_by_default()      # the same host-only default as every node (docs/safety.md)
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest='verb', required=True)
    p = sub.add_parser('pub', help='publish one message (reliable QoS), like ros2 topic pub --once')
    p.add_argument('topic')
    p.add_argument('type')
    p.add_argument('values', nargs='?', default='{}')
    p.add_argument('--rate', type=float, default=0.0,
                   help='publish at this rate (Hz) until Ctrl-C, like ros2 topic pub -r; 0 = once')
    e = sub.add_parser('echo', help="print messages (QoS matched to the publishers')")
    e.add_argument('topic')
    e.add_argument('type')
    e.add_argument('--count', type=int, default=0, help='stop after this many (0 = forever)')
    e.add_argument('--reliable', action='store_true', help='reliable QoS if no publisher is seen yet')
    c = sub.add_parser('call', help='call a service once')
    c.add_argument('service')
    c.add_argument('type')
    c.add_argument('values', nargs='?', default='{}')
    a = ap.parse_args(argv)

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from rclpy.qos import QoSProfile
    from . import qos
    rclpy.init()
    node = Node('tiltwing_cli')
    try:
        cls = load_type(a.type)
        if a.verb == 'pub':
            pub = node.create_publisher(cls, a.topic, qos.COMMAND)
            deadline = time.monotonic() + 2.0  # give discovery a moment, as ros2 topic pub does
            while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            msg = fill(cls(), yaml.safe_load(a.values))
            pub.publish(msg)
            print(f'published to {pub.topic_name}' + (f' at {a.rate:g} Hz (Ctrl-C to stop)' if a.rate > 0 else ''))
            while a.rate > 0 and rclpy.ok():
                rclpy.spin_once(node, timeout_sec=1.0 / a.rate)
                pub.publish(msg)
            rclpy.spin_once(node, timeout_sec=0.2)
        elif a.verb == 'echo':
            seen = [0]

            def cb(m):
                print(yaml.safe_dump(to_dict(m), sort_keys=False).rstrip() + '\n---', flush=True)
                seen[0] += 1
            node.create_subscription(cls, a.topic, cb, _echo_qos(node, a, qos, QoSProfile))
            while rclpy.ok() and (a.count == 0 or seen[0] < a.count):
                rclpy.spin_once(node, timeout_sec=0.1)
        else:
            cli = node.create_client(cls, a.service)
            if not cli.wait_for_service(timeout_sec=5.0):
                print(f'service {a.service} not available', file=sys.stderr)
                return 1
            fut = cli.call_async(fill(cls.Request(), yaml.safe_load(a.values)))
            rclpy.spin_until_future_complete(node, fut, timeout_sec=10.0)
            if not fut.done():
                print(f'service {a.service} did not answer within 10 s', file=sys.stderr)
                return 1
            print(yaml.safe_dump(to_dict(fut.result()), sort_keys=False).rstrip())
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
