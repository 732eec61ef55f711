"""A stand-in zenoh session for driving SimServer's callbacks in-process: every put is recorded
(key, bytes); subscribers, queryables, tokens and liveliness are inert.  The golden digests and the
fuzz tests use it; the bus itself is tested over a real router elsewhere."""

from __future__ import annotations


class StandInPublisher:
    def __init__(self, key: str, log: list) -> None:
        self.key, self.log = key, log

    def put(self, data: bytes) -> None:
        self.log.append((self.key, bytes(data)))

    def undeclare(self) -> None:
        pass

    def declare_matching_listener(self, cb):
        return self


class StandInSession:
    def __init__(self) -> None:
        self.log: list[tuple[str, bytes]] = []

    def declare_publisher(self, key, **kw) -> StandInPublisher:
        return StandInPublisher(str(key), self.log)

    def declare_subscriber(self, *a, **kw) -> StandInPublisher:
        return StandInPublisher("", [])

    declare_queryable = declare_subscriber

    def declare_token(self, key) -> StandInPublisher:
        return StandInPublisher(str(key), [])

    def liveliness(self):
        return self
