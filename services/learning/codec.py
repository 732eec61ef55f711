"""Weight codec: a learner's weights w1..w4 in one rcssserver say message (<= 10 characters).

Format (10 characters, one message, so no sequence numbers are needed)::

    T  a a  b b  c c  d d  C
    |  w1   w2   w3   w4   check symbol
    tag: 'K' = weights of the kicker, 'R' = weights of the receiver

Symbols: the 71 characters ``0-9 a-z A-Z - . + * / ? < > _`` of rcssserver's say alphabet
``[-0-9a-zA-Z ().+*/?<>_]`` (74 symbols).  Space and parentheses are left out on purpose: in
rcssserver's unquoted ``(say MSG)`` form they would split or end the message, and a space at an end
may be trimmed on the way.  A symbol's value is its index in that string.

Weights: each weight is two symbols, a code c = 71 * v0 + v1 in 0..5040.
* c in 0..5038 is q = c - 2519 in -2519..2519, decoded as ``sign(q) * S * expm1(|q| * D)`` with S = 1
  and D = log1p(W_MAX / S) / 2519, W_MAX = 1e5.  This is a float-like (log-companded) code: the step
  is D * (S + |w|), so the relative error is at most expm1(D/2) ~ 0.23 % (0.0023 * (1 + |w|) absolute;
  about +-0.05 at w = 20).  Negative weights keep their sign; |w| > 1e5 saturates at 1e5 (with
  eps = 0.1, |r| <= 100, T = 10 and U in [0, 10] a weight moves at most 10 per episode, so 2000
  episodes from [10, 30] stay below 20 030: saturation never happens in the paper's setting).
* c = 5039 means "heuristic not used" (None); c = 5040 is invalid.

Check symbol: C = sum_{i=0..8} (i + 1) * v_i mod 71 over the tag and the eight weight symbols.
71 is prime and every position weight 1..9 is non-zero modulo 71, so *every* single-symbol
substitution (and every swap of two different neighbouring symbols) changes the check and is
rejected.  A random foreign 10-character message with the right tag passes with probability 1/71,
which is why the decoder also needs the sender to be the right teammate (see teammate.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

SYMBOLS = "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ-.+*/?<>_"
BASE = len(SYMBOLS)  # 71, prime
_VALUE = {ch: i for i, ch in enumerate(SYMBOLS)}

TAGS = {"kicker": "K", "receiver": "R"}
N_WEIGHTS = 4
MSG_LEN = 1 + 2 * N_WEIGHTS + 1  # 10

Q_MAX = 2519
CODE_NONE = 2 * Q_MAX + 1  # 5039
SCALE = 1.0
W_MAX = 1.0e5
STEP = math.log1p(W_MAX / SCALE) / Q_MAX
#: bound on |decode(encode(w)) - w| for |w| <= W_MAX
REL_ERROR = math.expm1(STEP / 2.0)


def max_error(w: float) -> float:
    """Quantisation error bound for weight w (|w| <= W_MAX)."""
    return REL_ERROR * (SCALE + abs(w)) + 1e-12


def quantise(w: float | None) -> int:
    """Weight -> code 0..5039 (5039 = None)."""
    if w is None:
        return CODE_NONE
    w = float(w)
    if not math.isfinite(w):
        raise ValueError(f"cannot encode a non-finite weight {w!r}")
    q = min(Q_MAX, int(round(math.log1p(min(abs(w), W_MAX) / SCALE) / STEP)))
    return (q if w >= 0 else -q) + Q_MAX


def dequantise(c: int) -> float | None:
    """Code -> weight (None for the 'unused' code); ValueError for an invalid code."""
    if c == CODE_NONE:
        return None
    if not 0 <= c < CODE_NONE:
        raise ValueError(f"invalid weight code {c}")
    q = c - Q_MAX
    mag = SCALE * math.expm1(abs(q) * STEP)
    return mag if q >= 0 else -mag


def _check(values: Sequence[int]) -> int:
    return sum((i + 1) * v for i, v in enumerate(values)) % BASE


def encode_weights(ws: Sequence[float | None], role: str = "kicker") -> list[str]:
    """Encode w1..w4 (a 5th entry, w5, is ignored: only w1..w4 are told) as say messages.

    Returns a list with one 10-character message.
    """
    if role not in TAGS:
        raise ValueError(f"role must be one of {sorted(TAGS)}, got {role!r}")
    ws = list(ws)
    if len(ws) < N_WEIGHTS or len(ws) > N_WEIGHTS + 1:
        raise ValueError(f"expected 4 (or 5) weights, got {len(ws)}")
    values = [_VALUE[TAGS[role]]]
    for w in ws[:N_WEIGHTS]:
        c = quantise(w)
        values += [c // BASE, c % BASE]
    values.append(_check(values))
    return ["".join(SYMBOLS[v] for v in values)]


def decode_message(msg, role: str) -> tuple[float | None, ...] | None:
    """Decode one message said by a learner of the given role; None if it is not a valid one."""
    if not isinstance(msg, str) or len(msg) != MSG_LEN or msg[0] != TAGS.get(role):
        return None
    try:
        values = [_VALUE[ch] for ch in msg]
    except KeyError:
        return None
    if _check(values[:-1]) != values[-1]:
        return None
    out = []
    for i in range(N_WEIGHTS):
        c = values[1 + 2 * i] * BASE + values[2 + 2 * i]
        if c > CODE_NONE:
            return None
        out.append(dequantise(c))
    return tuple(out)


class WeightDecoder:
    """Stateful decoder for the weights of one teammate role.

    ``feed(msg)`` returns the decoded (w1, w2, w3, w4) for a valid message of that role and None for
    anything else (garbled, foreign, the listener's own echo, non-strings).  ``last`` holds the most
    recent accepted weights; ``accepted`` / ``rejected`` count messages.
    """

    def __init__(self, role: str):
        if role not in TAGS:
            raise ValueError(f"role must be one of {sorted(TAGS)}, got {role!r}")
        self.role = role
        self.last: tuple[float | None, ...] | None = None
        self.accepted = 0
        self.rejected = 0

    def feed(self, msg) -> tuple[float | None, ...] | None:
        ws = decode_message(msg, self.role)
        if ws is None:
            self.rejected += 1
            return None
        self.accepted += 1
        self.last = ws
        return ws
