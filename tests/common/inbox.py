"""What a session receives under one run's keys, for the bus tests (test_auth.py, test_tls.py).

ACL denials are silent, so the tests check them by reception: a put that must be dropped is followed
by one on the sender's own key, and the inbox sees the second and not the first.
"""

from __future__ import annotations

import threading
import time


class Inbox:
    """Everything a session receives under ``fk/<run>/**``, puts and liveliness tokens."""

    def __init__(self, session, run: str) -> None:
        self.keys: list[str] = []
        self.tokens: set[str] = set()
        self._lock = threading.Condition()
        self._subs = [session.declare_subscriber(f"fk/{run}/**", self._put),
                      session.liveliness().declare_subscriber(f"fk/{run}/alive/*", self._token, history=True)]

    def _put(self, sample) -> None:
        with self._lock:
            self.keys.append(str(sample.key_expr))
            self._lock.notify_all()

    def _token(self, sample) -> None:
        with self._lock:
            (self.tokens.add if str(sample.kind).endswith("PUT") else self.tokens.discard)(str(sample.key_expr))
            self._lock.notify_all()

    def wait(self, predicate, timeout: float = 5.0) -> bool:
        deadline = time.monotonic() + timeout
        with self._lock:
            while not predicate(self):
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._lock.wait(left)
            return True

    def wait_for(self, key: str, timeout: float = 5.0) -> bool:
        """Wait until a put on ``key`` has arrived."""
        return self.wait(lambda inbox: key in inbox.keys, timeout)

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
