"""Readiness of a node's links (hb_common.readiness) with real rclpy nodes in one process, over real DDS."""


from hb_common import topics
from hb_common.node_main import make_executor
from hb_common.readiness import input_waits, output_waits
from hb_common.testing import spin_until
from hb_msgs.msg import ShaftState, ValveVoltage
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

NS = "/readiness_test"      # a namespace of its own: the relative rig topics resolve inside it
QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)



def test_an_output_read_only_by_a_monitor_waits_for_the_loops_next_node(context):
    driver, monitor, plant = (Node(n, namespace=NS, context=context) for n in ("driver", "monitor", "plant"))
    executor = make_executor(context)
    for node in (driver, monitor, plant):
        executor.add_node(node)
    pub = driver.create_publisher(ValveVoltage, topics.VOLTAGE_COMMAND, QOS)
    monitor.create_subscription(ValveVoltage, topics.VOLTAGE_COMMAND, lambda m: None, QOS)
    spin_until(executor, lambda: pub.get_subscription_count() == 1, "the monitor's reader to match")
    # matched by a monitor only: the old readiness (a subscriber count > 0) said ready here
    assert output_waits(driver, pub) is None
    assert output_waits(driver, pub, loop_peer=True) == f"{NS}/{topics.VOLTAGE_COMMAND}: no loop node reads it yet"

    sub = plant.create_subscription(ValveVoltage, topics.VOLTAGE_COMMAND, lambda m: None, QOS)
    plant.create_publisher(ShaftState, topics.STATE, QOS)          # the plant writes a rig topic: a loop node
    spin_until(executor, lambda: output_waits(driver, pub, loop_peer=True) is None, "the plant's reader to match")
    assert pub.get_subscription_count() == 2 and input_waits(sub) is None


def test_a_known_reader_the_writer_has_not_matched_keeps_it_waiting(context):
    driver, late = (Node(n, namespace=NS, context=context) for n in ("driver", "late"))
    executor = make_executor(context)
    for node in (driver, late):
        executor.add_node(node)
    pub = driver.create_publisher(ValveVoltage, topics.VOLTAGE_COMMAND, QOS)
    assert output_waits(driver, pub) is None                        # no reader known: nothing to wait for
    # a transient-local reader never matches a volatile writer: known in the graph, never matched
    unmatched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
    sub = late.create_subscription(ValveVoltage, topics.VOLTAGE_COMMAND, lambda m: None, unmatched)
    spin_until(executor, lambda: len(driver.get_subscriptions_info_by_topic(pub.topic_name)) == 1,
                "the reader to be known in the driver's graph")
    assert output_waits(driver, pub) == f"{NS}/{topics.VOLTAGE_COMMAND}: 0 of 1 readers matched"
    assert input_waits(sub) == f"{NS}/{topics.VOLTAGE_COMMAND}: no writer matched"
