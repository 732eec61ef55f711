"""A tiny bus client run as its own OS process by the common/ tests.

    python tests/common/probe.py pub ENDPOINT KEY TEXT       put TEXT on KEY every 50 ms (<= 10 s)
    python tests/common/probe.py sub ENDPOINT KEY             print RECEIVED <payload> for the first sample
    python tests/common/probe.py token ENDPOINT KEY           declare a liveliness token, print READY, sleep
    python tests/common/probe.py echo ENDPOINT KEY            reply to every sample on KEY/ping on KEY/pong
"""

from __future__ import annotations

import sys
import threading
import time

from common.bus import BusConfig, close_quietly, declare_token, open_session


def main() -> int:
    what, endpoint, key = sys.argv[1:4]
    session = open_session(BusConfig(mode="client", connect=[endpoint]), wait_s=10)
    try:
        if what == "pub":
            text = sys.argv[4].encode()
            print("READY", flush=True)
            for _ in range(200):
                session.put(key, text)
                time.sleep(0.05)
        elif what == "sub":
            got = threading.Event()

            def on_sample(sample):
                print("RECEIVED " + sample.payload.to_bytes().decode(), flush=True)
                got.set()

            sub = session.declare_subscriber(key, on_sample)
            print("READY", flush=True)
            got.wait(10)
            sub.undeclare()
        elif what == "token":
            token = declare_token(session, key)  # keep the object: a dropped token is undeclared
            print("READY", flush=True)
            time.sleep(30)
            token.undeclare()
        elif what == "echo":
            pub = session.declare_publisher(key + "/pong")
            sub = session.declare_subscriber(key + "/ping", lambda s: pub.put(s.payload.to_bytes()))
            print("READY", flush=True)
            time.sleep(60)
            sub.undeclare()
    finally:
        close_quietly(session)
    return 0


if __name__ == "__main__":
    sys.exit(main())
