"""In-process links (hb_common.in_process) with real rclpy nodes in one process, over real DDS."""

import threading

from hb_common import messages
from hb_common.in_process import InProcessLinks, LinkedPublisher, LinkedSubscription, cdr_header_stamp_ns, heard
from hb_common.node_main import make_executor
from hb_common.testing import spin_until
from hb_msgs.msg import RecessPressure
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message

QOS = QoSProfile(depth=10)


def test_the_stamp_is_read_from_cdr_in_either_byte_order():
    raw = serialize_message(messages.pressure_msg(12_345_678_901, [1.0, 2.0, 3.0, 4.0]))
    assert cdr_header_stamp_ns(raw) == 12_345_678_901
    big = bytes([0, 0, 0, 0]) + (12).to_bytes(4, "big") + (345_678_901).to_bytes(4, "big")
    assert cdr_header_stamp_ns(big) == 12_345_678_901
    assert cdr_header_stamp_ns(b"\x00\x07" + bytes(10)) is None and cdr_header_stamp_ns(b"\x00\x01") is None



def test_a_linked_message_is_handed_over_at_once_and_its_dds_copy_dropped(context):
    links = InProcessLinks()
    links.enabled = True
    plant, driver, outsider = (Node(n, context=context) for n in ("plant", "driver", "outsider"))
    got: list[int] = []
    sub = links.subscription(driver, RecessPressure, "/cmd", lambda m: got.append(messages.stamp_to_ns(m.header.stamp)),
                             QOS)
    pub = links.publisher(plant, RecessPressure, "/cmd", QOS)
    other = outsider.create_publisher(RecessPressure, "/cmd", QOS)      # not linked: like another process
    assert isinstance(sub, LinkedSubscription) and isinstance(pub, LinkedPublisher)
    executor = make_executor(context)
    for node in (plant, driver, outsider):
        executor.add_node(node)
    spin_until(executor, lambda: sub.get_publisher_count() == 2 and pub.get_subscription_count() == 1, "matching")

    pub.publish(messages.pressure_msg(1_000, [1.0] * 4))
    assert got == [1_000]                       # in the publishing call, before any spin
    assert pub.dds_skipped == 1                 # its only DDS reader is the linked subscription: no copy sent
    other.publish(messages.pressure_msg(2_000, [2.0] * 4))
    spin_until(executor, lambda: len(got) == 2, "the outsider's message over DDS")
    assert got == [1_000, 2_000] and sub.handed_over == 1

    monitor = Node("monitor", context=context)  # a reader outside the links: now the DDS copy goes out
    seen: list[int] = []
    monitor.create_subscription(RecessPressure, "/cmd", lambda m: seen.append(messages.stamp_to_ns(m.header.stamp)),
                                QOS)
    executor.add_node(monitor)
    spin_until(executor, lambda: pub.get_subscription_count() == 2, "matching the monitor")
    pub.publish(messages.pressure_msg(3_000, [3.0] * 4))
    spin_until(executor, lambda: seen == [3_000] and sub.copies_dropped == 1, "the monitor's copy, ours dropped")
    assert got == [1_000, 2_000, 3_000] and pub.dds_skipped == 1

    links.clear()
    pub.publish(messages.pressure_msg(4_000, [4.0] * 4))     # unlinked now: over DDS only, and once
    spin_until(executor, lambda: len(got) == 4, "the message over DDS after clear()")
    assert got == [1_000, 2_000, 3_000, 4_000] and sub.handed_over == 2
    executor.shutdown()
    for node in (plant, driver, outsider, monitor):
        node.destroy_node()


def test_a_linked_subscription_subscribes_over_dds_only_once_an_outside_publisher_appears(context):
    links = InProcessLinks()
    links.enabled = True
    plant, driver = (Node(n, context=context) for n in ("plant", "driver"))
    got: list[int] = []
    sub = links.subscription(driver, RecessPressure, "/cmd", lambda m: got.append(messages.stamp_to_ns(m.header.stamp)),
                             QOS)
    pub = links.publisher(plant, RecessPressure, "/cmd", QOS)
    executor = make_executor(context)
    for node in (plant, driver):
        executor.add_node(node)
    spin_until(executor, lambda: driver.count_publishers("/cmd") == 1, "the graph knowing the linked publisher")
    sub.look_for_outsiders()
    assert sub.subscription is None and sub.get_publisher_count() == 1     # only linked publishers: no copies
    pub.publish(messages.pressure_msg(1_000, [1.0] * 4))
    assert got == [1_000] and sub.copies_dropped == 0 and pub.dds_skipped == 1     # and no reader outside

    outsider = Node("outsider", context=context)
    other = outsider.create_publisher(RecessPressure, "/cmd", QOS)
    executor.add_node(outsider)
    spin_until(executor, lambda: sub.subscription is not None and sub.get_publisher_count() == 2,
               "the subscription over DDS, matched to both publishers")
    other.publish(messages.pressure_msg(2_000, [2.0] * 4))
    spin_until(executor, lambda: len(got) == 2, "the outsider's message over DDS")
    assert got == [1_000, 2_000]
    executor.shutdown()
    for node in (plant, driver, outsider):
        node.destroy_node()


def test_a_message_is_heard_only_with_a_linked_subscription_or_a_reader_outside(context):
    links = InProcessLinks()
    links.enabled = True
    plant, driver = (Node(n, context=context) for n in ("plant", "driver"))
    pressures = links.publisher(plant, RecessPressure, "/pressures", QOS)    # read by no rig node
    commands = links.publisher(plant, RecessPressure, "/cmd", QOS)
    links.subscription(driver, RecessPressure, "/cmd", lambda m: None, QOS)
    plain = plant.create_publisher(RecessPressure, "/plain", QOS)              # a one-node process's publisher
    assert not heard(pressures) and heard(commands) and heard(plain)
    executor = make_executor(context)
    for node in (plant, driver):
        executor.add_node(node)
    monitor = Node("monitor", context=context)     # a recorder, say: from its match on the pressures are heard
    monitor.create_subscription(RecessPressure, "/pressures", lambda m: None, QOS)
    executor.add_node(monitor)
    spin_until(executor, lambda: pressures.get_subscription_count() == 1, "matching the monitor")
    assert heard(pressures)
    executor.shutdown()
    for node in (plant, driver, monitor):
        node.destroy_node()


def test_in_a_chain_the_hand_over_is_at_once_and_the_dds_publish_follows_the_chain(context):
    links = InProcessLinks()
    links.enabled = True
    plant, driver, monitor = (Node(n, context=context) for n in ("plant", "driver", "monitor"))
    got: list[int] = []
    seen: list[int] = []
    linked = links.subscription(driver, RecessPressure, "/cmd",
                                lambda m: got.append(messages.stamp_to_ns(m.header.stamp)), QOS)
    pub = links.publisher(plant, RecessPressure, "/cmd", QOS)
    monitor.create_subscription(RecessPressure, "/cmd", lambda m: seen.append(messages.stamp_to_ns(m.header.stamp)),
                                QOS)
    executor = make_executor(context)
    for node in (plant, driver, monitor):
        executor.add_node(node)
    spin_until(executor, lambda: pub.get_subscription_count() == 1, "matching the monitor")
    assert linked.subscription is None          # every publisher of the topic is linked

    other_thread: list[object] = []
    assert links.deferred() is None
    with links.chain():
        pub.publish(messages.pressure_msg(1_000, [1.0] * 4))
        with links.chain():                     # nested: published with the outermost
            pub.publish(messages.pressure_msg(2_000, [2.0] * 4))
        assert got == [1_000, 2_000]            # handed over in the publishing calls
        owed = links.deferred()
        assert owed is not None and [messages.stamp_to_ns(m.header.stamp) for _, m in owed] == [1_000, 2_000]
        thread = threading.Thread(target=lambda: other_thread.append(links.deferred()))
        thread.start()
        thread.join()
    assert other_thread == [None]               # a chain is its thread's own
    assert links.deferred() is None
    spin_until(executor, lambda: len(seen) == 2, "the chain's DDS publishes")
    assert seen == [1_000, 2_000]
    # held back for the caller: handed over at once, over DDS only when the caller publishes what is owed
    owed: list = []
    with links.chain(owed):
        pub.publish(messages.pressure_msg(3_000, [3.0] * 4))
    with links.chain(owed):
        pub.publish(messages.pressure_msg(4_000, [4.0] * 4))
    assert got[-2:] == [3_000, 4_000] and len(owed) == 2
    executor.spin_once(timeout_sec=0.2)
    assert seen == [1_000, 2_000]               # nothing went out over DDS yet
    links.publish_owed(owed)
    assert owed == []
    spin_until(executor, lambda: len(seen) == 4, "the owed DDS publishes")
    assert seen == [1_000, 2_000, 3_000, 4_000]
    executor.shutdown()
    for node in (plant, driver, monitor):
        node.destroy_node()


def test_disabled_links_are_plain_rclpy_endpoints(context):
    node = Node("plain", context=context)
    links = InProcessLinks()
    assert not isinstance(links.publisher(node, RecessPressure, "/a", QOS), LinkedPublisher)
    assert not isinstance(links.subscription(node, RecessPressure, "/a", print, QOS), LinkedSubscription)
    assert links.publishers("/a") == 0          # a plain publisher is not counted as linked
    node.destroy_node()
