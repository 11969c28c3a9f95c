#!/usr/bin/env python3
"""A screenshot of the console during ``make demo``: the README's picture (docs/console.png).

    .venv/bin/python tools/console_screenshot.py [--after 25] [--out docs/console.png] [DEMO_ARGS ...]

Runs the demo (its console on a free port), waits ``--after`` s into the
session, and takes the page with headless Chromium (catheter_harness.browser).
"""

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from catheter_harness.browser import Browser
from catheter_harness.waiting import wait_until

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--after', type=float, default=25.0, help='s into the session (default 25)')
    parser.add_argument('--out', type=Path, default=ROOT / 'docs' / 'console.png')
    args, demo_args = parser.parse_known_args(argv)
    output = Path(tempfile.mkdtemp(prefix='console-shot-'))
    log = output / 'demo.out'
    with open(log, 'w') as stream:
        demo = subprocess.Popen([str(Path(sys.executable).parent / 'catheter_demo'), '--console-port', '0',
                                 '--output-dir', str(output), *demo_args], stdout=stream,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    try:
        url = wait_until(lambda: (re.search(r'console: (\S+)', log.read_text()) or [None, None])[1], 120,
                         'the demo to print the console URL', between=time.sleep)
        with Browser(width=1500, height=1000) as browser:
            browser.open(url)
            browser.wait_for('window.consoleState', 30)
            time.sleep(args.after)
            args.out.write_bytes(browser.screenshot())
        print(f'{args.out} ({url})')
    finally:
        demo.terminate()
        demo.wait(timeout=60)
    return 0


if __name__ == '__main__':
    sys.exit(main())
