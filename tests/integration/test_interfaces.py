"""The interfaces the integration tests subscribe to beyond the cell's own, in the project venv:
tf2_msgs/msg/TFMessage (/tf, /tf_static; no wheel on PyPI, so scripts/build_msgs.sh builds
msgs/tf2_msgs into the venv) and visualization_msgs/msg/MarkerArray (the ros-visualization-msgs
wheel). Each goes over DDS between two rclpy participants (two contexts) in this process and comes
back field for field; TFMessage is also checked to be the standard type on the wire (its DDS type
name and type hash), so that it matches what a ROS 2 tf2 stack publishes."""
from __future__ import annotations

import ctypes

import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from conftest import Client, next_domain

# What a ROS 2 Jazzy/Kilted tf2 stack registers for tf2_msgs/msg/TFMessage.
TF_DDS_TYPE = "tf2_msgs::msg::dds_::TFMessage_"
TF_TYPE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
# tf2_ros' QoS: /tf as a stream, /tf_static latched for late joiners.
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
TF_STATIC_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture
def pair():
    """A publishing and a subscribing client, each its own DDS participant, on a fresh domain."""
    domain = next_domain()
    pub, sub = Client(domain, "interfaces_pub"), Client(domain, "interfaces_sub")
    yield pub, sub
    sub.close()
    pub.close()


def _transform(parent: str, child: str, sec: int, t, q):
    from geometry_msgs.msg import TransformStamped

    ts = TransformStamped()
    ts.header.stamp.sec, ts.header.stamp.nanosec = sec, 250_000_000
    ts.header.frame_id, ts.child_frame_id = parent, child
    ts.transform.translation.x, ts.transform.translation.y, ts.transform.translation.z = t
    r = ts.transform.rotation
    r.x, r.y, r.z, r.w = q
    return ts


def _tf_message():
    from tf2_msgs.msg import TFMessage

    return TFMessage(transforms=[
        _transform("world", "base_link", 12, (0.5, -0.25, 0.0), (0.0, 0.0, 0.38268343, 0.92387953)),
        _transform("base_link", "tool0", 13, (0.1, 0.2, 0.3), (0.5, 0.5, 0.5, 0.5)),
    ])


def _assert_tf_equal(got, sent):
    assert len(got.transforms) == len(sent.transforms) == 2
    for g, s in zip(got.transforms, sent.transforms):
        assert (g.header.frame_id, g.child_frame_id) == (s.header.frame_id, s.child_frame_id)
        assert (g.header.stamp.sec, g.header.stamp.nanosec) == (s.header.stamp.sec, s.header.stamp.nanosec)
        gt, st = g.transform.translation, s.transform.translation
        assert (gt.x, gt.y, gt.z) == (st.x, st.y, st.z)
        gr, sr = g.transform.rotation, s.transform.rotation
        assert (gr.x, gr.y, gr.z, gr.w) == (sr.x, sr.y, sr.z, sr.w)
    assert got == sent


def _publish_until_received(pub: Client, sub: Client, publisher, msg, received: list, what: str):
    """Publishes every 0.1 s until the subscriber has a message (discovery takes a moment)."""
    for _ in range(100):
        publisher.publish(msg)
        sub.spin_for(0.1)
        if received:
            return received[0]
    raise AssertionError(f"no {what} received within 10 s")


def test_tf_message_is_the_standard_type_on_the_wire():
    """The Fast DDS typesupport names the type as rmw_fastrtps registers it: the same name as a
    tf2 stack's, so that a subscriber of ours and a real tf2 publisher match."""
    from tf2_msgs.msg import TFMessage

    TFMessage.__class__.__import_type_support__()
    assert TFMessage._TYPE_SUPPORT is not None
    lib = ctypes.CDLL("libtf2_msgs__rosidl_typesupport_fastrtps_c.so")
    get = lib.rosidl_typesupport_fastrtps_c__get_message_type_support_handle__tf2_msgs__msg__TFMessage
    get.restype = ctypes.POINTER(ctypes.c_void_p * 2)  # rosidl_message_type_support_t: identifier, data
    handle = get().contents
    names = ctypes.cast(handle[1], ctypes.POINTER(ctypes.c_char_p * 2)).contents  # namespace, name
    namespace, name = names[0].decode(), names[1].decode()
    assert f"{namespace}::dds_::{name}_" == TF_DDS_TYPE


@pytest.mark.parametrize("topic", ["/tf", "/tf_static"])
def test_tf_message_round_trip(pair, topic):
    from tf2_msgs.msg import TFMessage

    pub, sub = pair
    qos = TF_STATIC_QOS if topic == "/tf_static" else TF_QOS
    sent = _tf_message()
    received: list = []
    publisher = pub.node.create_publisher(TFMessage, topic, qos)
    if topic == "/tf_static":
        # Latched: published once before the subscriber exists, delivered to it as a late joiner.
        publisher.publish(sent)
        sub.node.create_subscription(TFMessage, topic, received.append, qos)
        sub.spin_until(lambda: received, 15, f"the latched message on {topic}")
        got = received[0]
    else:
        sub.node.create_subscription(TFMessage, topic, received.append, qos)
        got = _publish_until_received(pub, sub, publisher, sent, received, f"TFMessage on {topic}")
    assert isinstance(got, TFMessage)
    _assert_tf_equal(got, sent)

    # The graph shows the standard type and its standard type hash (the node's name arrives
    # separately from the endpoint, on ros_discovery_info: wait for it).
    types = dict(sub.node.get_topic_names_and_types())
    assert types[topic] == ["tf2_msgs/msg/TFMessage"]
    infos = sub.spin_until(
        lambda: [i for i in sub.node.get_publishers_info_by_topic(topic) if i.node_name == "interfaces_pub"],
        10, f"the publisher of {topic} in the graph")
    assert len(infos) == 1 and infos[0].topic_type == "tf2_msgs/msg/TFMessage"
    assert str(infos[0].topic_type_hash) == TF_TYPE_HASH


def test_marker_array_round_trip(pair):
    from builtin_interfaces.msg import Duration
    from geometry_msgs.msg import Point
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray

    pub, sub = pair
    cube = Marker(ns="grasps", id=7, type=Marker.CUBE, action=Marker.ADD, frame_locked=True,
                  lifetime=Duration(sec=2, nanosec=500))
    cube.header.frame_id, cube.header.stamp.sec = "world", 42
    cube.pose.position.x, cube.pose.position.y, cube.pose.position.z = 0.4, -0.1, 0.05
    cube.pose.orientation.w = 1.0
    cube.scale.x, cube.scale.y, cube.scale.z = 0.05, 0.06, 0.07
    cube.color = ColorRGBA(r=1.0, g=0.5, b=0.25, a=0.75)
    line = Marker(ns="path", id=8, type=Marker.LINE_STRIP, action=Marker.ADD, text="approach",
                  points=[Point(x=0.0, y=0.0, z=0.1), Point(x=0.1, y=0.2, z=0.3)],
                  colors=[ColorRGBA(r=0.0, g=1.0, b=0.0, a=1.0)] * 2)
    line.header.frame_id = "base_link"
    line.scale.x = 0.01
    sent = MarkerArray(markers=[cube, line])

    received: list = []
    publisher = pub.node.create_publisher(MarkerArray, "/affgrasp/markers", 10)
    sub.node.create_subscription(MarkerArray, "/affgrasp/markers", received.append, 10)
    got = _publish_until_received(pub, sub, publisher, sent, received, "MarkerArray")

    assert isinstance(got, MarkerArray)
    g_cube, g_line = got.markers
    assert (g_cube.ns, g_cube.id, g_cube.type, g_cube.action) == ("grasps", 7, Marker.CUBE, Marker.ADD)
    assert (g_cube.header.frame_id, g_cube.header.stamp.sec) == ("world", 42)
    assert (g_cube.pose.position.x, g_cube.pose.position.y, g_cube.pose.position.z) == (0.4, -0.1, 0.05)
    assert (g_cube.scale.x, g_cube.scale.y, g_cube.scale.z) == (0.05, 0.06, 0.07)
    assert (g_cube.color.r, g_cube.color.g, g_cube.color.b, g_cube.color.a) == (1.0, 0.5, 0.25, 0.75)
    assert g_cube.frame_locked and (g_cube.lifetime.sec, g_cube.lifetime.nanosec) == (2, 500)
    assert (g_line.type, g_line.text, g_line.header.frame_id) == (Marker.LINE_STRIP, "approach", "base_link")
    assert [(p.x, p.y, p.z) for p in g_line.points] == [(0.0, 0.0, 0.1), (0.1, 0.2, 0.3)]
    assert len(g_line.colors) == 2 and g_line.colors[1].g == 1.0
    assert got == sent
    assert dict(sub.node.get_topic_names_and_types())["/affgrasp/markers"] == ["visualization_msgs/msg/MarkerArray"]
