import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.learning import Learner, Situation, TeammateModel
from services.learning.codec import (
    MSG_LEN,
    SYMBOLS,
    W_MAX,
    WeightDecoder,
    decode_message,
    encode_weights,
    max_error,
)

SAY_RE = re.compile(r"^[-0-9a-zA-Z ().+*/?<>_]{1,10}$")
RCSS_ALPHABET = "-0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ ().+*/?<>_"

weight = st.one_of(
    st.none(),
    st.floats(-W_MAX, W_MAX, allow_nan=False),
    st.floats(-100, 100, allow_nan=False),
)


def test_alphabets():
    assert len(RCSS_ALPHABET) == 74 and len(set(RCSS_ALPHABET)) == 74
    assert set(SYMBOLS) <= set(RCSS_ALPHABET) and len(SYMBOLS) == 71


@settings(max_examples=300, deadline=None)
@given(st.lists(weight, min_size=4, max_size=4), st.sampled_from(["kicker", "receiver"]))
def test_round_trip_within_quantisation_error(ws, role):
    msgs = encode_weights(ws, role)
    assert len(msgs) == 1
    for m in msgs:
        assert len(m) <= 10 and SAY_RE.match(m)
    out = WeightDecoder(role).feed(msgs[0])
    assert out is not None
    for w, d in zip(ws, out, strict=True):
        if w is None:
            assert d is None
        else:
            assert abs(d - w) <= max_error(w)
            assert d == 0.0 or np.sign(d) == np.sign(w)


def test_error_bound_is_small_for_typical_weights():
    assert max_error(20.0) < 0.06
    assert max_error(-3.0) < 0.01
    out = decode_message(encode_weights([1e9, -1e9, 0.0, 25.0])[0], "kicker")
    assert out[0] == pytest.approx(W_MAX) and out[1] == pytest.approx(-W_MAX)  # saturates, keeps sign
    assert out[2] == 0.0


def test_five_weights_accepted_w5_not_sent_and_bad_input_rejected():
    m5 = encode_weights([1.0, 2.0, 3.0, 4.0, 99.0])
    assert m5 == encode_weights([1.0, 2.0, 3.0, 4.0])
    with pytest.raises(ValueError):
        encode_weights([1.0, float("nan"), 3.0, 4.0])
    with pytest.raises(ValueError):
        encode_weights([1.0, 2.0])
    with pytest.raises(ValueError):
        encode_weights([1.0, 2.0, 3.0, 4.0], role="goalie")


def test_every_single_character_corruption_is_rejected():
    rng = np.random.default_rng(0)
    for _ in range(20):
        ws = [None if rng.random() < 0.2 else float(rng.normal(20, 30)) for _ in range(4)]
        msg = encode_weights(ws, "receiver")[0]
        assert decode_message(msg, "receiver") is not None
        for i in range(MSG_LEN):
            for ch in RCSS_ALPHABET:
                if ch == msg[i]:
                    continue
                bad = msg[:i] + ch + msg[i + 1:]
                assert decode_message(bad, "receiver") is None, (msg, bad)


def test_adjacent_swaps_are_rejected():
    rng = np.random.default_rng(1)
    for _ in range(200):
        msg = encode_weights([float(v) for v in rng.normal(0, 100, 4)], "kicker")[0]
        for i in range(MSG_LEN - 1):
            if msg[i] != msg[i + 1]:
                assert decode_message(msg[:i] + msg[i + 1] + msg[i] + msg[i + 2:], "kicker") is None


def test_foreign_messages_rejected():
    m = encode_weights([10.0, 20.0, 30.0, 40.0], "kicker")[0]
    assert decode_message(m, "receiver") is None  # wrong role (e.g. own echo)
    for junk in ("", "hello", m[:-1], m + "0", None, 12, b"K000000000", "pass 3"):
        assert decode_message(junk, "kicker") is None
    d = WeightDecoder("kicker")
    assert d.feed("x") is None and d.rejected == 1 and d.last is None
    assert d.feed(m) is not None and d.accepted == 1


SIT = Situation(kicker=(28.0, 3.0), receiver=(40.0, 8.0), opponents=[(51.0, 1.0), (44.0, 2.0)])


def test_teammate_model_prior_then_update_and_prediction():
    tm = TeammateModel("receiver", (1, 2, 3, 4), prior=20.0, teammate_id="l2")
    assert tm.weights == (20.0, 20.0, 20.0, 20.0) and not tm.known
    # only U4 matters -> the predicted cell is the receiver's own cell
    msg = encode_weights([0.0, 0.0, 0.0, 50.0], "receiver")[0]
    assert tm.hear(msg, sender="l2")
    assert tm.known and tm.weights[3] == pytest.approx(50.0, abs=0.2)
    from services.learning.cells import cell_of
    assert tm.predict(SIT) == cell_of(40.0, 8.0)
    # only U2 -> the centre goal cell
    tm.hear(encode_weights([0.0, 50.0, 0.0, 0.0], "receiver")[0], sender="l2")
    assert tm.predict(SIT) == 33


def test_teammate_model_unchanged_by_foreign_or_garbled_input():
    tm = TeammateModel("kicker", (1, 2, 3), teammate_id="l1")
    good = encode_weights([11.0, 12.0, 13.0, None], "kicker")[0]
    assert tm.hear(good, sender="l1")
    before = tm.weights
    other = encode_weights([99.0, 99.0, 99.0, None], "kicker")[0]
    garbled = good[:3] + ("0" if good[3] != "0" else "1") + good[4:]
    inputs = [
        (other, "r2"),  # right format, wrong sender (an opponent)
        (other, "l2"),  # own echo of a kicker-tagged message from someone else
        (garbled, "l1"),
        (encode_weights([99.0, 99.0, 99.0, 99.0], "kicker")[0], "l1"),  # wrong heuristic set (exp mismatch)
        (encode_weights([99.0, 99.0, 99.0, None], "receiver")[0], "l1"),  # wrong role tag
        ("hello", "l1"),
        ({"ev": "end"}, "trainer"),
        (None, None),
    ]
    for msg, sender in inputs:
        assert not tm.hear(msg, sender)
        assert tm.weights == before
    assert tm.updates == 1 and tm.ignored == len(inputs)


def test_learners_exchange_weights_through_messages():
    for exp in (1, 2, 3, 4):
        k = Learner("kicker", exp, seed=1, teammate_id="l2")
        r = Learner("receiver", exp, seed=2, teammate_id="l1")
        for m in k.weights_messages():
            assert SAY_RE.match(m)
            assert r.hear_teammate(m, sender="l1")
            assert not k.hear_teammate(m, sender="l1")  # own echo is not the teammate
        for m in r.weights_messages():
            assert k.hear_teammate(m, sender="l2")
        for mine, model in ((k, r.teammate), (r, k.teammate)):
            for j in range(4):
                w = mine.weights[j]
                assert (w is None) == (model.weights[j] is None)
                if w is not None:
                    assert model.weights[j] == pytest.approx(w, abs=max_error(w))


def test_learner_default_sender_check_uses_contract_ids():
    k = Learner("kicker", 1, seed=0)  # teammate l2 by default
    msg = Learner("receiver", 1, seed=5).weights_messages()[0]
    assert not k.hear_teammate(msg, sender="l3")
    assert k.teammate.weights == (20.0, 20.0, 20.0, 20.0)  # still the prior: stale until a valid message
    assert k.hear_teammate(msg, sender="l2")
    assert k.teammate.known
