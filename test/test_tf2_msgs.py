"""
tf2_msgs as `make venv` builds it (tools/build_tf2_msgs.sh) or a ROS install provides it.

The TFMessage the nodes publish on /tf must be Jazzy's own: same fields, and the same type
hash on the ROS graph, or a stock ROS install (RViz, tf2_ros) would not match our publisher.
"""

from conftest import spin_until
from geometry_msgs.msg import TransformStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile
from tf2_msgs.msg import TFMessage

#: TFMessage's type hash in ROS 2 Jazzy (its share/tf2_msgs/msg/TFMessage.json).
JAZZY_TF_MESSAGE_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'


def transform(parent: str, child: str, x: float, y: float, sec: int) -> TransformStamped:
    """Return a TransformStamped with a translation and a quarter turn about z."""
    t = TransformStamped()
    t.header.frame_id = parent
    t.header.stamp.sec = sec
    t.child_frame_id = child
    t.transform.translation.x = x
    t.transform.translation.y = y
    t.transform.rotation.z = 0.5 ** 0.5
    t.transform.rotation.w = 0.5 ** 0.5
    return t


def test_message_has_jazzys_one_field():
    """The message is `geometry_msgs/TransformStamped[] transforms` and nothing else."""
    assert TFMessage.get_fields_and_field_types() == {
        'transforms': 'sequence<geometry_msgs/TransformStamped>'}


def test_type_hash_on_the_graph_is_jazzys(ros_context):
    """The hash a publisher advertises (from the C type support) equals Jazzy's."""
    node = Node('tf_hash_probe', namespace='/tf2_hash_test', context=ros_context)
    try:
        node.create_publisher(TFMessage, 'tf', 1)
        infos = node.get_publishers_info_by_topic('/tf2_hash_test/tf')
        assert [info.topic_type for info in infos] == ['tf2_msgs/msg/TFMessage']
        assert str(infos[0].topic_type_hash) == JAZZY_TF_MESSAGE_HASH
    finally:
        node.destroy_node()


def test_round_trip_over_a_real_topic(executor, ros_context, namespace):
    """Two transforms published by one node arrive intact at another."""
    sender = Node('tf_sender', namespace=namespace, context=ros_context)
    receiver = Node('tf_receiver', namespace=namespace, context=ros_context)
    executor.add_node(sender)
    executor.add_node(receiver)
    received = []
    receiver.create_subscription(TFMessage, 'tf', received.append, QoSProfile(depth=10))
    publisher = sender.create_publisher(TFMessage, 'tf', QoSProfile(depth=10))
    spin_until(executor, lambda: publisher.get_subscription_count() > 0, 10.0,
               'the subscription to match')
    sent = TFMessage(transforms=[transform('odom', 'base_link', 1.5, -0.25, 7),
                                 transform('base_link', 'rear_left_steer', -0.5, 0.5, 7)])

    def publish_until_received():
        if not received:
            publisher.publish(sent)
        return bool(received)
    spin_until(executor, publish_until_received, 10.0, 'a TFMessage')
    got = received[0].transforms
    assert [(t.header.frame_id, t.child_frame_id) for t in got] == [
        ('odom', 'base_link'), ('base_link', 'rear_left_steer')]
    assert (got[0].transform.translation.x, got[0].transform.translation.y) == (1.5, -0.25)
    assert (got[1].transform.translation.x, got[1].transform.translation.y) == (-0.5, 0.5)
    assert got[0].transform.rotation.z == got[0].transform.rotation.w == 0.5 ** 0.5
    assert got[1].header.stamp.sec == 7
