"""QoS of the bag tools: the contract's profile per topic, and /clock's.

The recorder subscribes each topic with the profile its publishers offer
(so latched state arrives at once) and writes that profile into the bag's
metadata; the player publishes each topic with the contract's profile, and
a topic outside the contract with the profile the bag says it was offered.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from catheter_bags.bag_format import offered_qos
from catheter_common.qos import CLOCK_QOS, CONTRACT_QOS

# A recorder must not drop a sample while it writes the previous one.
RECORD_DEPTH = 100

# Publishing a topic outside the contract with a profile the bag does not give.
DEFAULT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def contract_qos(topic):
    """The contract's profile of ``topic`` (judged by its last name), or None."""
    if topic.strip('/') == 'clock':
        return CLOCK_QOS
    return CONTRACT_QOS.get(topic.rstrip('/').rsplit('/', 1)[-1])


def recording_qos(profile):
    """``profile`` with a deep history, to subscribe a recorder with."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
                      reliability=profile.reliability, durability=profile.durability)


def to_bag_qos(profile):
    """An rclpy profile as a bag's offered-QoS entry."""
    return offered_qos(profile.depth, profile.reliability.name, profile.durability.name)


def from_bag_qos(entries):
    """The first offered-QoS entry of a bag's topic as an rclpy profile (None: no entry)."""
    for entry in entries:
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=max(1, entry.depth),
            reliability=(ReliabilityPolicy.BEST_EFFORT if entry.reliability.name == 'BEST_EFFORT'
                         else ReliabilityPolicy.RELIABLE),
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if entry.durability.name == 'TRANSIENT_LOCAL'
                        else DurabilityPolicy.VOLATILE))
    return None
