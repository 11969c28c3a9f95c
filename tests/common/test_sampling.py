"""catheter_common.sampling in one process: the newest sample or every one, taken when asked.

No executor spins the sampler's node: what arrives waits in the middleware (at most the
profile's depth) until the owner takes it, and a take with nothing new gives nothing.
"""

import time

import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import UInt32

from catheter_common.sampling import Sampler

DEPTH = 5


def _qos(depth):
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def _wait(condition, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, 'timed out'
        time.sleep(0.01)


def test_newest_drops_the_older_samples_and_each_gives_every_one_up_to_the_depth(context):
    owner = rclpy.create_node('sampling_owner', namespace='/sampled', context=context)
    sampler = Sampler(owner)
    try:
        assert sampler.node.get_namespace() == '/sampled'
        newest = sampler.subscribe(UInt32, 'numbers', _qos(DEPTH))
        every = sampler.subscribe(UInt32, 'numbers', _qos(DEPTH))
        raw = sampler.subscribe(UInt32, 'numbers', _qos(1), raw=True)
        publisher = owner.create_publisher(UInt32, 'numbers', _qos(DEPTH))
        _wait(lambda: publisher.get_subscription_count() == 3)
        assert newest.newest() is None and list(every.each()) == []
        for k in range(DEPTH + 3):
            publisher.publish(UInt32(data=k))
        assert publisher.wait_for_all_acked(Duration(seconds=10.0))
        assert newest.newest().data == DEPTH + 2
        assert [m.data for m in every.each()] == list(range(3, DEPTH + 3))   # the depth's newest
        assert deserialize_message(raw.newest(), UInt32).data == DEPTH + 2
        assert newest.newest() is None and list(every.each()) == [] and raw.newest() is None
    finally:
        sampler.destroy()
        owner.destroy_node()
