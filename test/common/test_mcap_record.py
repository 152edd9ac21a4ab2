"""tiltwing_common.mcap_record: files an independent ROS 2 MCAP decoder reads back exactly."""
import pytest

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from tiltwing_common.mcap_record import SEPARATOR, McapRecorder, definition, type_name


def read(path):
    with open(path, 'rb') as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        header = r.get_header()
        return header, [(c.topic, s.name, m.log_time, d) for s, c, m, d in r.iter_decoded_messages()]


def test_type_names_and_definitions():
    from nav_msgs.msg import Odometry
    from tiltwing_msgs.msg import WingSync
    assert type_name(Odometry) == 'nav_msgs/msg/Odometry'
    text = definition(Odometry)
    # every nested type once, after the separator
    for dep in ('std_msgs/Header', 'builtin_interfaces/Time', 'geometry_msgs/PoseWithCovariance',
                'geometry_msgs/Pose', 'geometry_msgs/Point', 'geometry_msgs/Quaternion',
                'geometry_msgs/TwistWithCovariance', 'geometry_msgs/Twist', 'geometry_msgs/Vector3'):
        assert text.count(f'{SEPARATOR}\nMSG: {dep}\n') == 1, dep
    assert 'float64 phase_error_rad' in definition(WingSync)


def test_messages_round_trip_in_order_with_their_stamps(tmp_path):
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from tiltwing_msgs.msg import FlightMode
    path = tmp_path / 'sub' / 'x.mcap'
    with McapRecorder(str(path)) as rec:
        for k in range(5):
            js = JointState(name=['left_flap', 'right_flap'], position=[0.1 * k, -0.1 * k])
            js.header.stamp.sec, js.header.frame_id = k, 'base_link'
            rec.write('/wings/joint_states', js, k * 1_000_000_000)
        w = WrenchStamped()
        w.wrench.torque.y = 0.003
        rec.write('/control/wrench_command', w, 5_500_000_000)
        rec.write('/actuators/motor_command', Float64MultiArray(data=[0.7, 0.72]), 6_000_000_000)
        rec.write('/flight_mode', FlightMode(mode=1, target_mode=3), 7_000_000_000)
    assert rec.count == 8
    rec.write('/flight_mode', FlightMode(), 8_000_000_000)      # after close: ignored, no error
    header, msgs = read(path)
    assert header.profile == 'ros2'
    assert [m[0] for m in msgs] == ['/wings/joint_states'] * 5 + ['/control/wrench_command',
                                                                   '/actuators/motor_command', '/flight_mode']
    assert [m[2] for m in msgs[:5]] == [k * 1_000_000_000 for k in range(5)]
    assert list(msgs[3][3].position) == pytest.approx([0.3, -0.3]) and msgs[3][3].header.frame_id == 'base_link'
    assert msgs[5][3].wrench.torque.y == pytest.approx(0.003)
    assert list(msgs[6][3].data) == pytest.approx([0.7, 0.72])
    assert (msgs[7][1], msgs[7][3].mode, msgs[7][3].target_mode) == ('tiltwing_msgs/msg/FlightMode', 1, 3)
