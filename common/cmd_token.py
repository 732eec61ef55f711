"""A participant's cmd publisher that attaches its join token (docs/protocol-extensions.md "Join tokens").

A client that joins with ``InitRequest(token=True)`` gets a random token in the server's reply and
attaches it (the zenoh attachment of the put) to every cmd.  The server compares the attachment with
the token of the participant whose key the cmd is on before it decodes anything: a flood of payloads
from a client that did not join under that id costs the server one comparison each.

The token is known only once the join reply is in, while the first sense of the joined cycle may be
handled on zenoh's thread just before the joining thread has read that reply: from the join's request
(:meth:`CmdPublisher.joining`) to its reply (:meth:`CmdPublisher.arm`), and after the server was lost,
:meth:`CmdPublisher.put` waits for the token, bounded by :data:`TOKEN_WAIT_S`.  A server that issued no token (a PROTOCOL.md-only
server) gets the cmds without an attachment.
"""

from __future__ import annotations

import secrets
import threading

import zenoh

from common.protocol import JOIN_TOKEN_BYTES, InitReply

#: the longest a cmd waits for the join reply's token (the reply is on its way when a sense comes first)
TOKEN_WAIT_S = 0.5


#: the cmds' zenoh priority, above the default (data) of everything else: where QoS is on (not with
#: ``--lowlatency``), a router queues them apart from a flood at the default priority towards the server.
#: In one queue a player's cmd (congestion control BLOCK) waited behind the flood, the router's thread
#: blocked on it stopped reading the server's link, the server blocked on its next sense put, and zenoh
#: closed the link after 5 s (benchmarks/faults.py, case flood)
CMD_PRIORITY = zenoh.Priority.INTERACTIVE_HIGH


def new_token() -> bytes:
    """A fresh join token (server side): JOIN_TOKEN_BYTES random bytes."""
    return secrets.token_bytes(JOIN_TOKEN_BYTES)


class CmdPublisher:
    """One declared cmd publisher (congestion control BLOCK: the lockstep must not lose a cmd) whose
    puts carry the token of the last join (:meth:`arm`)."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self._pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK,
                                              priority=CMD_PRIORITY)
        self._token: bytes | None = None
        self._armed = threading.Event()   # clear from a join's request (or a lost server) to its reply
        self._armed.set()

    def joining(self) -> None:
        """A join is asked for: the cmds wait (bounded) for its reply's token."""
        self._armed.clear()

    def arm(self, reply: InitReply) -> None:
        """The join succeeded: attach ``reply.token`` from now on (none when the server gave none)."""
        self._token = reply.token
        self._armed.set()

    def disarm(self) -> None:
        """The server is lost: its token is void; the next cmds wait (bounded) for the next join."""
        self._armed.clear()
        self._token = None

    def put(self, data: bytes) -> None:
        if not self._armed.is_set():
            self._armed.wait(TOKEN_WAIT_S)
        token = self._token
        if token is None:
            self._pub.put(data)
        else:
            self._pub.put(data, attachment=token)

    def undeclare(self) -> None:
        self._pub.undeclare()
