"""bag_record killed with SIGKILL at random moments loses at most the last second it recorded,
and ``bag_record --recover`` makes what is on disk a complete bag that rosbags and mcap read."""

import random
import statistics
import time

import yaml
from mcap.reader import make_reader
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState

from catheter_bags import bag_record
from catheter_bags.bag_format import typestore
from catheter_bags.recovery import is_complete
from tests.harness import Probe
from tests.replay.test_bag_tools import EXIT_TIMEOUT, wait_for_recorder

KILLS = 20
SEED = 11
PERIOD = 0.01  # s between two joint_states (100 Hz)
RECORDING = (1.0, 3.0)  # s from the recorder matching the publisher to its SIGKILL
LOSS_BOUND = 1.0  # s: every message published this long before the kill must be in the bag
# joint_states as the contract offers it (reliable, latched), with a history deep enough
# that a starved recorder loses nothing to the publisher's keep-last.
PUBLISHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
JOINT_STATE = 'sensor_msgs/msg/JointState'


class _NumberedJointStates:
    """Publishes joint_states at 100 Hz from a probe timer, message i with position[0] = i;
    keeps (monotonic publish time, the CDR bytes published) of each."""

    def __init__(self, probe, topic):
        self.node = probe.node
        self.publisher = self.node.create_publisher(JointState, topic, PUBLISHED_QOS)
        self.sent = []
        self.timer = None

    def start(self):
        self.timer = self.node.create_timer(PERIOD, self._publish)

    def _publish(self):
        message = JointState(name=['rack_1'], position=[float(len(self.sent))])
        message.header.stamp = self.node.get_clock().now().to_msg()
        payload = serialize_message(message)  # once: the bytes the recorder must store
        self.publisher.publish(payload)
        self.sent.append((time.monotonic(), payload))

    def stop(self):
        if self.timer is not None:
            self.node.destroy_timer(self.timer)
        self.node.destroy_publisher(self.publisher)


def _payloads_in_every_reader(bag, topic):
    """The topic's payloads as rosbags' Reader, its AnyReader and the mcap library read them."""
    with Reader(bag) as reader:
        by_reader = [bytes(raw) for c, _, raw in reader.messages() if c.topic == topic]
    with AnyReader([bag]) as reader:  # checks the type hash against the definition in the file
        by_anyreader = [bytes(raw) for c, _, raw in reader.messages() if c.topic == topic]
    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        reader = make_reader(stream)
        assert reader.get_summary() is not None, f'{bag}: no MCAP summary after --recover'
        by_mcap = [m.data for _, c, m in reader.iter_messages(log_time_order=True) if c.topic == topic]
    assert by_anyreader == by_reader and by_mcap == by_reader, f'{bag}: the readers disagree'
    return by_reader


def _topic_metadata(bag, topic):
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert metadata['version'] == 9 and metadata['storage_identifier'] == 'mcap'
    return next(t['topic_metadata'] for t in metadata['topics_with_message_count']
                if t['topic_metadata']['name'] == topic)


def test_a_killed_recorder_loses_at_most_the_last_second(graph, tmp_path, capsys, record_property):
    rng = random.Random(SEED)
    windows_ms, counts = [], []
    for kill in range(KILLS):
        bag, topic = tmp_path / f'kill-{kill}', f'/kill{kill}/joint_states'
        # Each recording in its own namespace, so nothing of an earlier one reaches it, and
        # published by a participant of its own: one that outlived a SIGKILLed peer delivered
        # nothing for 2-3 s to a new one that took the dead one's ports (Fast DDS 2.14,
        # 5 restarts in 10, measured), which would stall the recording, not test it.
        recorder = graph.start('bag_record', args=['-o', str(bag), 'joint_states'],
                               ros_args=['-r', f'__ns:=/kill{kill}'], name=f'bag_record-{kill}')
        publisher = Probe(graph.domain_id, graph, name=f'joint_states_{kill}')
        try:
            stream = _NumberedJointStates(publisher, topic)
            wait_for_recorder(publisher, recorder, [topic])
            publisher.wait_until(lambda: stream.publisher.get_subscription_count() >= 1, EXIT_TIMEOUT,
                                 f'the publisher of {topic} to match bag_record')
            stream.start()
            publisher.spin_for(rng.uniform(*RECORDING))
            killed_at = time.monotonic()
            graph.kill(recorder)
        finally:
            publisher.close()
        sent = stream.sent

        assert recorder.returncode == -9, graph.report()
        assert not (bag / 'metadata.yaml').exists() and not is_complete(bag)
        assert bag_record.main(['bag_record', '--recover', str(bag)]) == 0
        assert f'{bag} recovered (mcap)' in capsys.readouterr().err
        recovered = _payloads_in_every_reader(bag, topic)

        # in order, byte for byte, none left out: what was published first, up to where the kill cut it
        assert recovered == [payload for _, payload in sent[:len(recovered)]], f'kill {kill}'
        due = sum(1 for published, _ in sent if published <= killed_at - LOSS_BOUND)
        assert len(recovered) >= due, (f'kill {kill}: {len(recovered)} messages recovered, but {due} '
                                       f'were published more than {LOSS_BOUND} s before the kill')
        first_lost = sent[len(recovered)][0] if len(recovered) < len(sent) else killed_at
        windows_ms.append((killed_at - first_lost) * 1e3)
        counts.append((len(recovered), len(sent)))
        described = _topic_metadata(bag, topic)
        assert described['type'] == JOINT_STATE
        assert described['type_description_hash'] == typestore().hash_rihs01(JOINT_STATE)
        offered = described['offered_qos_profiles'][0]
        assert (offered['reliability'], offered['durability']) == ('reliable', 'transient_local')

    summary = (f'loss window over {KILLS} SIGKILLs: max {max(windows_ms):.0f} ms, median '
               f'{statistics.median(windows_ms):.0f} ms (recovered/published: '
               + ', '.join(f'{r}/{s}' for r, s in counts) + ')')
    record_property('bag_record_loss_window_ms', f'max {max(windows_ms):.0f} '
                    f'median {statistics.median(windows_ms):.0f}')
    with capsys.disabled():
        print(f'\n{summary}')


def test_a_recorder_stopped_by_sigint_closes_its_bag_and_recover_leaves_it(graph, probe, tmp_path):
    bag = tmp_path / 'stopped'
    recorder = graph.start('bag_record', args=['-o', str(bag), 'joint_states'])
    stream = _NumberedJointStates(probe, '/joint_states')
    wait_for_recorder(probe, recorder, ['/joint_states'])
    stream.start()
    probe.spin_for(1.0)
    stream.stop()
    assert graph.stop(recorder) == 0, graph.report()
    assert is_complete(bag)
    before = {f.name: f.read_bytes() for f in bag.iterdir()}
    recovered = _payloads_in_every_reader(bag, '/joint_states')
    assert recovered and recovered == [payload for _, payload in stream.sent[:len(recovered)]]

    # the documented command, as a process
    check = graph.start('bag_record', args=['--recover', str(bag)], name='recover', expect_exit=True)
    probe.wait_until(lambda: not check.alive(), EXIT_TIMEOUT, 'bag_record --recover to finish')
    assert check.returncode == 0 and 'is complete' in check.output(), graph.report()
    assert {f.name: f.read_bytes() for f in bag.iterdir()} == before
