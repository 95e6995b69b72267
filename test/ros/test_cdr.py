"""The CDR codec of the per-step messages against rclpy's own serialization, layout by layout."""

import itertools

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from sr4c_contour.ros.conversions import (
    arrays_from_joint_state, clock_msg, joint_state_msg, MessageError, vector3_stamped)
from sr4c_contour.ros.conversions.cdr import (
    CDR_LE_HEADER, clock_cdr, clock_ns_from_cdr, JointStateCdrReader, JointStateCdrWriter,
    Vector3StampedCdrWriter)
from sr4c_contour.ros.topics import JOINT_NAMES

PANDA = tuple(f'panda_joint{i}' for i in range(1, 8))
UR = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
      'wrist_2_joint', 'wrist_3_joint')
ODD = ('a', 'bb', 'ccc', 'dddd', 'eeeee', 'ffffff', 'g')  # every string padding 0..3
NAME_SETS = (JOINT_NAMES, PANDA, UR, ODD)
FRAME_IDS = ('', 'a', 'ab', 'abc', 'abcd', 'abcdefg',
             'sender=/controller run=0123456789abcdef')  # the controller's origin text
FIELD_SETS = tuple(combo for r in range(4)
                   for combo in itertools.combinations(('position', 'velocity', 'effort'), r))
STAMPS = (0, 1, 999_999_999, 1_000_000_000, 123_456_789_012_345, (2**31 - 1) * 10**9 + 10**9 - 1)


def _values(rng, n):
    """Return n doubles with awkward members: signed zero, subnormal, huge, tiny."""
    values = rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n)
    special = np.array([-0.0, 5e-324, 1.7e308, -1e-300, 0.0, 3.0, -2.5])
    values[:min(n, 3)] = rng.choice(special, min(n, 3))
    return values


def _typed(names, frame_id, fields, values, stamp_ns):
    return joint_state_msg(names, *(values.get(f) for f in ('position', 'velocity', 'effort')),
                           stamp=stamp_ns, frame_id=frame_id)


def _layouts():
    return itertools.product(NAME_SETS, FRAME_IDS, FIELD_SETS)


def _defined_equal(ours: bytes, theirs: bytes, padding) -> bool:
    """Compare byte for byte outside the padding; rclpy may append bytes after the payload."""
    if len(theirs) < len(ours):
        return False
    mask = np.ones(len(ours), dtype=bool)
    for start, stop in padding:
        mask[start:stop] = False
    a = np.frombuffer(ours, np.uint8)
    b = np.frombuffer(theirs[:len(ours)], np.uint8)
    return bool(np.array_equal(a[mask], b[mask]))


@pytest.mark.parametrize('names,frame_id,fields', list(_layouts()))
def test_writer_writes_what_rclpy_serializes(names, frame_id, fields):
    rng = np.random.default_rng(len(names) * 100 + len(frame_id) * 10 + len(fields))
    writer = JointStateCdrWriter(names, frame_id, fields)
    for stamp in STAMPS:
        values = {f: _values(rng, len(names)) for f in fields}
        ours = writer.write(stamp, **values)
        reference = _typed(names, frame_id, fields, values, stamp)
        theirs = serialize_message(reference)
        assert ours[:4] == CDR_LE_HEADER
        assert _defined_equal(ours, theirs, writer.padding), (ours, theirs)
        back = deserialize_message(ours, JointState)
        assert back == reference
        for field in ('position', 'velocity', 'effort'):
            assert np.asarray(getattr(back, field)).tobytes() == \
                np.asarray(values.get(field, ()), dtype=np.float64).tobytes()


@pytest.mark.parametrize('names,frame_id,fields', list(_layouts()))
def test_reader_returns_what_the_typed_path_returns(names, frame_id, fields):
    rng = np.random.default_rng(7 + len(names) + len(frame_id) + len(fields))
    reader = JointStateCdrReader(names)
    for stamp in STAMPS:
        values = {f: _values(rng, len(names)) for f in fields}
        msg = _typed(names, frame_id, fields, values, stamp)
        parsed = reader.parse(serialize_message(msg))
        assert parsed is not None
        arrays, got_frame = parsed
        expected = arrays_from_joint_state(msg, names, require=())
        assert got_frame == frame_id
        assert arrays.stamp_ns == expected.stamp_ns == stamp
        for field in ('q', 'v', 'effort'):
            ours, typed = getattr(arrays, field), getattr(expected, field)
            assert (ours is None) == (typed is None)
            if ours is not None:
                assert ours.dtype == np.float64 and ours.flags.writeable
                assert ours.tobytes() == typed.tobytes()


def _raw(names, frame_id='', position=(), velocity=(), effort=(), stamp=Time(sec=3, nanosec=7)):
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(x) for x in position]
    msg.velocity = [float(x) for x in velocity]
    msg.effort = [float(x) for x in effort]
    return msg


def _not_fast(names, msg):
    return JointStateCdrReader(names).parse(serialize_message(msg)) is None


@pytest.mark.parametrize('names', NAME_SETS)
def test_reader_hands_other_layouts_to_the_typed_path(names):
    n = len(names)
    q = np.linspace(-1.0, 1.0, n)
    swapped = (names[1], names[0]) + tuple(names[2:])
    assert _not_fast(names, _raw(swapped, position=q))  # another order: the typed path sorts
    reordered = arrays_from_joint_state(_raw(swapped, position=q), names)
    assert reordered.q[0] == q[1]
    assert _not_fast(names, _raw(names[:-1], position=q[:-1]))  # a joint missing
    assert _not_fast(names, _raw(names + ('extra',), position=np.append(q, 0.0)))
    renamed = names[:-1] + (names[-1][:-1] + 'X',)  # same lengths, another name
    assert _not_fast(names, _raw(renamed, position=q))
    assert _not_fast(names, _raw(names, position=q[:-1]))  # a wrong length
    assert _not_fast(names, _raw(names, position=q, velocity=q[:-1]))
    assert _not_fast(names, _raw(names, position=q, effort=np.append(q, 1.0)))
    for field in ('position', 'velocity', 'effort'):
        for bad in (np.nan, np.inf, -np.inf):
            values = q.copy()
            values[n // 2] = bad
            arrays = {'position': q, field: values}
            msg = _raw(names, **arrays)
            assert _not_fast(names, msg)
            with pytest.raises(MessageError, match='not finite'):
                arrays_from_joint_state(msg, names, require=())


def test_reader_refuses_broken_buffers():
    names = JOINT_NAMES
    reader = JointStateCdrReader(names)
    data = serialize_message(_raw(names, 'frame', position=np.arange(6.0)))
    end = len(JointStateCdrWriter(names, 'frame').write(0, np.zeros(6)))
    assert reader.parse(data) is not None
    for cut in range(end):  # every truncation of the payload
        assert reader.parse(data[:cut]) is None
    assert reader.parse(b'\x00\x00' + data[2:]) is None  # big-endian CDR
    nul_missing = bytearray(data)
    nul_missing[4 + 12 + 5] = ord('x')  # the frame_id's NUL
    assert reader.parse(bytes(nul_missing)) is None
    not_utf8 = bytearray(data)
    not_utf8[4 + 12] = 0xff
    assert reader.parse(bytes(not_utf8)) is None
    bad_nanosec = bytearray(data)
    bad_nanosec[8:12] = (10**9).to_bytes(4, 'little')
    assert reader.parse(bytes(bad_nanosec)) is None
    with pytest.raises(MessageError):
        arrays_from_joint_state(deserialize_message(bytes(bad_nanosec), JointState), names)


def test_reader_ignores_padding_content_and_trailing_bytes():
    names = ODD
    writer = JointStateCdrWriter(names, 'ab', ('position', 'effort'))
    data = bytearray(writer.write(5, np.ones(7), effort=np.full(7, 2.0)))
    for start, stop in writer.padding:
        data[start:stop] = b'\xa5' * (stop - start)
    parsed = JointStateCdrReader(names).parse(bytes(data) + b'\x01\x02\x03')
    assert parsed is not None
    assert parsed[1] == 'ab' and parsed[0].q.tolist() == [1.0] * 7
    assert parsed[0].effort.tolist() == [2.0] * 7 and parsed[0].v is None


def test_writer_checks_as_the_typed_builder_does():
    writer = JointStateCdrWriter(JOINT_NAMES, '', ('effort',))
    good = writer.write(10, effort=np.arange(6.0))
    for bad in (np.array([1.0, np.nan, 0, 0, 0, 0]), np.zeros(5), [0.0] * 7, 'abc'):
        with pytest.raises(MessageError) as ours:
            writer.write(11, effort=bad)
        with pytest.raises(MessageError) as typed:
            joint_state_msg(JOINT_NAMES, effort=bad, stamp=11)
        assert str(ours.value) == str(typed.value)
    for stamp in (-1, 2**31 * 10**9, 1.5, True):
        with pytest.raises(MessageError, match='builtin_interfaces/Time'):
            writer.write(stamp, effort=np.zeros(6))
    with pytest.raises(MessageError, match='position is empty'):
        writer.write(1, position=np.zeros(6), effort=np.zeros(6))
    with pytest.raises(MessageError, match='effort is filled'):
        writer.write(1)
    # a refused call left the template as it was: the same call writes the same bytes
    assert writer.write(10, effort=np.arange(6.0)) == good
    # lists and integer arrays are accepted as joint_state_msg accepts them
    assert writer.write(10, effort=[0, 1, 2, 3, 4, 5]) == good
    with pytest.raises(MessageError, match='duplicate'):
        JointStateCdrWriter(('a', 'a'))
    with pytest.raises(MessageError, match='unknown JointState fields'):
        JointStateCdrWriter(JOINT_NAMES, '', ('positions',))


def test_clock_is_what_rclpy_serializes():
    for stamp in STAMPS:
        assert clock_cdr(stamp) == serialize_message(clock_msg(stamp))
        assert deserialize_message(clock_cdr(stamp), Clock) == clock_msg(stamp)
    for stamp in (-1, 2**31 * 10**9, 0.5):
        with pytest.raises(MessageError, match='builtin_interfaces/Time'):
            clock_cdr(stamp)


def test_clock_stamp_is_read_back_from_what_rclpy_serializes():
    """The stamp of rclpy's bytes; None (the typed path) for what the reader does not read."""
    for stamp in STAMPS:
        assert clock_ns_from_cdr(serialize_message(clock_msg(stamp))) == stamp
    data = serialize_message(clock_msg(STAMPS[-1]))
    assert clock_ns_from_cdr(data[:-1]) is None  # truncated
    assert clock_ns_from_cdr(b'\x00\x00' + data[2:]) is None  # big-endian header
    odd = serialize_message(Clock(clock=Time(sec=1, nanosec=10**9)))  # nanosec of a second
    assert clock_ns_from_cdr(odd) is None


@pytest.mark.parametrize('frame_id', FRAME_IDS + ('base_link', 'local_task_frame'))
def test_vector3_stamped_is_what_rclpy_serializes(frame_id):
    rng = np.random.default_rng(len(frame_id))
    writer = Vector3StampedCdrWriter(frame_id)
    for stamp in STAMPS:
        vector = _values(rng, 3)
        ours = writer.write(stamp, vector)
        reference = vector3_stamped(vector, stamp=stamp, frame_id=frame_id)
        assert _defined_equal(ours, serialize_message(reference), writer.padding)
        back = deserialize_message(ours, Vector3Stamped)
        assert back == reference
        assert np.array([back.vector.x, back.vector.y, back.vector.z]).tobytes() == \
            vector.tobytes()
    for bad in (np.array([0.0, np.nan, 1.0]), np.zeros(2)):
        with pytest.raises(MessageError) as ours:
            writer.write(1, bad)
        with pytest.raises(MessageError) as typed:
            vector3_stamped(bad, stamp=1, frame_id=frame_id)
        assert str(ours.value) == str(typed.value)
