"""Someone on the operator's network who tries to steer the robot through its link (a test's program).

    link_intruder.py WAY ENDPOINT SITE FOREIGN SECONDS SPEED

WAY: ``no-certificate`` (TLS, no client certificate), ``foreign-ca`` (a certificate of another
site's CA), ``plain-tcp`` (no TLS at all), ``outsider`` (a certificate of the right CA whose name
may do nothing) or ``viewer`` (a name that may only watch). Each puts tip_velocity commands
(linear x = SPEED, so the test tells them apart, stamped now: never stale) on the command key for
SECONDS s, and prints one JSON line: whether its session opened and how many puts it made.
"""

import json
import sys
import time
from pathlib import Path

import zenoh
from geometry_msgs.msg import TwistStamped
from rclpy.serialization import serialize_message

from catheter_link.contract import COMMAND_KEYS
from catheter_link.relay import envelope

PUT_PERIOD = 0.01


def _config(way, endpoint, site, foreign):
    host = {'foreign-ca': foreign / 'operator', 'outsider': site / 'outsider', 'viewer': site / 'viewer'}.get(way)
    name = {'foreign-ca': 'operator'}.get(way, way)
    if way == 'plain-tcp':
        link = {'protocols': ['tcp']}
        endpoint = 'tcp/' + endpoint.partition('/')[2]
    else:
        tls = {'root_ca_certificate': str(site / 'ca' / 'ca.crt'), 'enable_mtls': host is not None}
        if host is not None:
            tls.update(connect_certificate=str(host / f'{name}.crt'), connect_private_key=str(host / f'{name}.key'))
        link = {'protocols': ['tls'], 'tls': tls}
    return {'mode': 'client', 'connect': {'endpoints': [endpoint], 'timeout_ms': 3000},
            'scouting': {'multicast': {'enabled': False}, 'gossip': {'enabled': False}},
            'transport': {'link': link}}


def main(argv):
    way, endpoint, site, foreign, seconds, speed = argv[1:7]
    zenoh.init_log_from_env_or('error')
    config = _config(way, endpoint, Path(site), Path(foreign))
    try:
        session = zenoh.open(zenoh.Config.from_json5(json.dumps(config)))
    except zenoh.ZError as exc:
        print(json.dumps({'way': way, 'opened': False, 'error': str(exc)[:200], 'puts': 0}), flush=True)
        return 0
    message = TwistStamped()
    message.header.frame_id = 'catheter_base'
    message.twist.linear.x = float(speed)
    puts, deadline = 0, time.monotonic() + float(seconds)
    while time.monotonic() < deadline:
        now = time.time_ns()
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(now, 1_000_000_000)
        session.put(f'{COMMAND_KEYS}/tip_velocity', serialize_message(message), attachment=envelope(now, puts))
        puts += 1
        time.sleep(PUT_PERIOD)
    session.close()
    print(json.dumps({'way': way, 'opened': True, 'puts': puts}), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
