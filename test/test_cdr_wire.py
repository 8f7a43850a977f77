"""The nodes' wire path without message objects: the CDR bytes they publish and the decode of what they take.

``Float64MultiArrayEncoder`` writes what ``rclpy.serialization.serialize_message`` writes (the
same length; rclpy reads it back as the same message, every float to the bit; the only bytes
that may differ are CDR's alignment padding, which rclpy leaves uninitialised and the encoder
zeroes), for any layout and any floats; a contract message published that way is what
``decode_raw`` returns on the other side.
"""
import math
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from flywheel_hybrid.ros import contract
from flywheel_hybrid.ros.cdr import Float64MultiArrayEncoder, decode_float64_multiarray_cdr, encode_clock_cdr
from flywheel_hybrid.ros.nodes.common import decode_raw

FUZZ = settings(max_examples=1000, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])
U32 = st.integers(0, 2 ** 32 - 1)
FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)
LABELS = st.text(st.characters(blacklist_characters="\0"), max_size=12)
DIMS = st.lists(st.tuples(LABELS, U32, U32), max_size=3)


def _bits(xs):
    return [struct.pack("<d", x) for x in xs]


def _message(dims, data_offset, data):
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label=lab, size=sz, stride=stv) for lab, sz, stv in dims]
    m.layout.data_offset = data_offset
    m.data = data
    return m


@FUZZ
@given(DIMS, U32, st.lists(FLOATS, max_size=24))
def test_encoder_writes_what_rclpy_serializes(dims, data_offset, data):
    ours = Float64MultiArrayEncoder(dims, data_offset).encode(data)
    theirs = serialize_message(_message(dims, data_offset, data))
    assert len(ours) == len(theirs)
    back = deserialize_message(ours, Float64MultiArray)
    assert [(d.label, d.size, d.stride) for d in back.layout.dim] == [(lab, sz, stv) for lab, sz, stv in dims]
    assert back.layout.data_offset == data_offset
    assert _bits(back.data) == _bits(data)
    assert _bits(decode_float64_multiarray_cdr(ours)) == _bits(data)
    # where the two differ, it is padding: zero in ours (rclpy's holds whatever the buffer held)
    assert all(a == 0 for a, b in zip(ours, theirs) if a != b)


@pytest.mark.parametrize("topic", contract.CONTROL_TOPICS, ids=lambda t: t.name)
def test_a_contract_message_on_the_wire_is_what_the_receiver_decodes(topic):
    """The bytes ``contract_pub`` publishes carry the contract's layout and decode to the same tick and signal."""
    encoder = Float64MultiArrayEncoder([(topic.signal.__name__, topic.size, topic.size)])
    mid = [f.lo if not math.isfinite(f.hi - f.lo) else 0.5 * (f.lo + f.hi) for f in topic.signal.FIELDS]
    sig = topic.signal.from_values(mid)
    raw = encoder.encode(contract.encode(1234, sig))
    msg = deserialize_message(raw, Float64MultiArray)
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [(topic.signal.__name__, topic.size, topic.size)]
    tick, back = decode_raw(topic, raw)
    assert tick == 1234 and _bits(back.to_list()) == _bits(sig.to_list())
    # what rclpy's own message would have carried decodes the same way
    tick2, back2 = decode_raw(topic, serialize_message(msg))
    assert tick2 == tick and _bits(back2.to_list()) == _bits(back.to_list())


@pytest.mark.parametrize("topic", contract.CONTROL_TOPICS, ids=lambda t: t.name)
def test_bytes_that_are_no_message_are_refused_with_the_reason(topic):
    with pytest.raises(contract.ContractError, match=f"{topic.name}: undecodable message .*too short"):
        decode_raw(topic, b"\x00\x01\x00\x00")
    with pytest.raises(contract.ContractError, match="undecodable message .*encapsulation"):
        decode_raw(topic, b"\x00\x07\x00\x00" + bytes(32))


def test_a_label_with_a_nul_is_refused():
    """A CDR string ends at its NUL (rclpy would cut the label there): the encoder refuses it."""
    with pytest.raises(ValueError, match="NUL"):
        Float64MultiArrayEncoder([("a\0b", 1, 1)])


@FUZZ
@given(st.integers(0, 2 ** 31 - 2), st.floats(0.0, 1.0, exclude_max=True))     # sec + frac < 2 ** 31 (int32)
def test_the_plants_clock_bytes_are_what_rclpy_serializes(sec, frac):
    """``/clock`` on the wire: ``encode_clock_cdr`` writes what serialize_message writes for the Clock."""
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    t = sec + frac
    whole = int(t)
    nanosec = int(round((t - whole) * 1e9))        # as the plant built the message before
    theirs = serialize_message(Clock(clock=Time(sec=whole, nanosec=nanosec)))
    assert encode_clock_cdr(t) == theirs
    back = deserialize_message(encode_clock_cdr(t), Clock)
    assert (back.clock.sec, back.clock.nanosec) == (whole, nanosec)


@pytest.mark.parametrize("tick", [0, 1, 99, 100, 19_499, 2 ** 26])
def test_the_clock_of_a_tick_is_its_time(tick):
    from rosgraph_msgs.msg import Clock

    back = deserialize_message(encode_clock_cdr(tick * 0.01), Clock)
    assert abs(back.clock.sec + back.clock.nanosec * 1e-9 - tick * 0.01) < 1e-6
