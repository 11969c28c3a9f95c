"""A console client on the operator's host (run in its namespace): the page's websocket, no browser.

    console_client.py URL TOKEN SECONDS

Reads the console's snapshots for SECONDS, then clicks e-stop (``{"control": "estop"}``) and
reads on until the answer comes back and the handle shows the e-stop (at most SECONDS more).
Prints one JSON line: the snapshots' rate, whether the robot's state and handle showed, the
control's answer and the handle's state at the end.
"""

import json
import sys
import time

from websockets.sync.client import connect


def main(url, token, seconds):
    summary = {'snapshots': 0, 'rate': 0.0, 'insertion': None, 'handle': None, 'answer': None,
               'estop_shown': False}
    with connect(f"{url.replace('http', 'ws', 1)}ws?token={token}", proxy=None, open_timeout=10) as ws:
        assert json.loads(ws.recv(timeout=10))['type'] == 'scene'
        first = last = None
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            snapshot = json.loads(ws.recv(timeout=5))
            if snapshot.get('type') != 'state':
                continue
            summary['snapshots'] += 1
            first, last = first or snapshot['stamp'], snapshot['stamp']
            summary['insertion'] = snapshot['insertion']
            summary['handle'] = snapshot['handle'] and snapshot['handle']['state']
        if last is not None and last > first:
            summary['rate'] = round((summary['snapshots'] - 1) / (last - first), 1)
        ws.send(json.dumps({'control': 'estop'}))
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not (summary['answer'] and summary['estop_shown']):
            snapshot = json.loads(ws.recv(timeout=5))
            if snapshot.get('type') != 'state':
                continue
            if (snapshot.get('last_control') or {}).get('control') == 'estop':
                summary['answer'] = snapshot['last_control']
            summary['estop_shown'] = bool(snapshot['handle'] and snapshot['handle']['estop'])
    print(json.dumps(summary))


if __name__ == '__main__':
    main(sys.argv[1], sys.argv[2], float(sys.argv[3]))
