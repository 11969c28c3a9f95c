"""Other traffic on the link: a steady UDP stream, run inside a network namespace.

    cross_traffic.py ADDRESS:PORT BITS_PER_SECOND [PACKET_BYTES]

Sends PACKET_BYTES (default 1000) datagrams to ADDRESS:PORT, paced to BITS_PER_SECOND
(payload), until SIGINT/SIGTERM. Nobody needs to listen: the datagrams only take their
share of the link (the robot's kernel drops them).
"""

import signal
import socket
import sys
import time

DISCARD_PORT = 9    # nobody listens there


def main(argv):
    host, port = argv[1].rsplit(':', 1)
    rate, size = float(argv[2]), int(argv[3]) if len(argv) > 3 else 1000
    interval = size * 8 / rate          # s between datagrams
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    signal.signal(signal.SIGINT, lambda *_: stop.append(True))
    payload = bytes(size)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        due = time.monotonic()
        while not stop:
            try:
                sender.sendto(payload, (host, int(port)))
            except OSError:
                pass                    # a full queue or an ICMP error: other traffic does not care
            due += interval
            time.sleep(max(0.0, due - time.monotonic()))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
