"""
The per-step messages as serialized CDR bytes: JointState, Clock and Vector3Stamped.

The controller's ``joint_states`` and robot_sim's ``joint_effort_command`` cost more in rclpy's
conversion between CDR and a Python message (a list of names, three arrays, a header) than in
the control step. This module reads and writes their serialized form directly (little-endian
XCDR1 as rmw_fastrtps writes it: a 4-byte encapsulation header, then the payload, aligned
relative to the payload start; a string is a uint32 length that counts its NUL, a sequence a
uint32 count, doubles aligned to 8, an empty sequence without padding).

- :class:`JointStateCdrWriter`: a per-layout template (names, frame_id and which of position,
  velocity, effort are filled, fixed per run) whose stamp and values are overwritten through
  numpy views; :meth:`~JointStateCdrWriter.write` checks the values as
  :func:`~sr4c_contour.ros.conversions.joint_state_msg` does (same :class:`MessageError`)
  and returns the bytes that ``Publisher.publish`` sends as they are.
- :func:`clock_cdr`: a ``/clock`` tick (12 bytes), :func:`clock_ns_from_cdr` its stamp
  back (None for a buffer it does not read: the typed path);
  :class:`Vector3StampedCdrWriter`: the
  controller's error vectors (``geometry_msgs/Vector3Stamped``, a fixed frame_id).
- :class:`JointStateCdrReader`: parses a received message whose names are the expected ones in
  their order, each field empty or one value per joint, all finite; anything else (another
  order, unknown names, a wrong length, NaN, a non-UTF-8 frame_id, a truncated or big-endian
  buffer) returns None, and the caller takes the typed path (``deserialize_message`` and
  :func:`~sr4c_contour.ros.conversions.arrays_from_joint_state`), which accepts or refuses
  it exactly as before. On what it accepts the reader returns the arrays that path returns.
  Padding bytes are not compared (rclpy leaves them undefined) and bytes after the payload are
  ignored, as rclpy's deserializer ignores them (its ``serialize_message`` returns 8 more bytes
  than the payload when a double sequence is empty).

The wire is unchanged: these are the bytes rclpy's ``serialize_message`` writes (tested for
every layout the nodes use), so ``ros2 topic echo``, bags and other readers see typed messages.
"""

import math
import struct
from typing import Optional, Sequence

import numpy as np
from sr4c_contour.ros.conversions.base import _check_names, _finite_vector, _MAX_TIME_NS, \
    MessageError, NS_PER_S
from sr4c_contour.ros.conversions.joint_state import JointStateArrays

CDR_LE_HEADER = b'\x00\x01\x00\x00'
"""The encapsulation header of little-endian XCDR1 (rmw_fastrtps writes options 0)."""
_FIELDS = ('position', 'velocity', 'effort')
_STAMP = struct.Struct('<iI')
_UINT32 = struct.Struct('<I')


def _pad(payload: bytearray, alignment: int, padding: Optional[list] = None) -> None:
    count = -len(payload) % alignment
    if count and padding is not None:
        padding.append((len(payload), len(payload) + count))
    payload.extend(b'\x00' * count)


def _put_string(payload: bytearray, text: bytes, padding: Optional[list] = None) -> None:
    _pad(payload, 4, padding)
    payload.extend(_UINT32.pack(len(text) + 1))
    payload.extend(text + b'\x00')


def _names_block(names: Sequence[str]) -> tuple[bytes, tuple[tuple[int, int], ...]]:
    """
    Return the serialized name sequence (count included) as it is at a 4-aligned offset.

    :return: the bytes, and the (start, end) ranges in them that are not padding: a writer's
        padding bytes are not defined (rclpy leaves them as they were in its buffer).
    """
    block = bytearray(_UINT32.pack(len(names)))
    ranges = [[0, 4]]
    for name in names:
        _pad(block, 4)
        start = len(block)
        _put_string(block, name.encode('utf-8'))
        if ranges[-1][1] == start:
            ranges[-1][1] = len(block)
        else:
            ranges.append([start, len(block)])
    return bytes(block), tuple((a, b) for a, b in ranges)


class JointStateCdrWriter:
    """
    A JointState of one layout, serialized once; each :meth:`write` refills stamp and values.

    :param names: the joint names, unique (the order of the value vectors).
    :param frame_id: header.frame_id.
    :param fields: which of 'position', 'velocity', 'effort' carry one value per joint; the
        others are empty sequences.
    :raises MessageError: on duplicate names or an unknown field.
    """

    def __init__(self, names: Sequence[str], frame_id: str = '',
                 fields: Sequence[str] = ('position',)) -> None:
        """Lay the template out and make one float64 view per filled field."""
        self.names = _check_names('joint names', names)
        self.frame_id = str(frame_id)
        unknown = [f for f in fields if f not in _FIELDS]
        if unknown:
            raise MessageError(f'unknown JointState fields {unknown}, expected some of '
                               f'{_FIELDS}')
        self.fields = tuple(f for f in _FIELDS if f in fields)
        n = len(self.names)
        payload = bytearray(8)  # stamp: int32 sec, uint32 nanosec
        padding: list[tuple[int, int]] = []
        _put_string(payload, self.frame_id.encode('utf-8'), padding)
        _pad(payload, 4, padding)
        payload.extend(_UINT32.pack(n))
        for name in self.names:
            _put_string(payload, name.encode('utf-8'), padding)
        offsets = {}
        for field in _FIELDS:
            filled = field in self.fields
            _pad(payload, 4, padding)
            payload.extend(_UINT32.pack(n if filled else 0))
            if filled and n:
                _pad(payload, 8, padding)
                offsets[field] = len(payload)
                payload.extend(bytes(8 * n))
        self._buffer = bytearray(CDR_LE_HEADER) + payload
        head = len(CDR_LE_HEADER)
        self.padding = tuple((head + a, head + b) for a, b in padding)
        """The (start, end) ranges of alignment padding in the bytes :meth:`write` returns
        (zeros here; other writers, rclpy's included, leave them undefined)."""
        self._views = {f: np.frombuffer(self._buffer, np.float64, n, head + o)
                       for f, o in offsets.items()}
        self._n = n

    def write(self, stamp_ns: int, position=None, velocity=None, effort=None) -> bytes:
        """
        Return the serialized message with this stamp and these values.

        Everything is checked first (as :func:`joint_state_msg` checks it, same errors), so a
        refused call leaves the template as it was.

        :param stamp_ns: header.stamp, integer ns in builtin_interfaces/Time's range.
        :param position: one value per joint if 'position' is a filled field, else None.
        :param velocity: likewise for 'velocity'.
        :param effort: likewise for 'effort'.
        :return: the CDR bytes, encapsulation header included.
        :raises MessageError: for a wrong length, a non-finite value, a value for an empty
            field or a missing one for a filled field, or a stamp out of range.
        """
        given = {'position': position, 'velocity': velocity, 'effort': effort}
        checked = {}
        for field, values in given.items():
            if (values is None) != (field not in self.fields):
                raise MessageError(f'JointState {field} is '
                                   f'{"filled" if field in self.fields else "empty"} in this '
                                   f'layout, got {"no values" if values is None else "values"}')
            if values is not None:
                checked[field] = _checked(field, values, self.names)
        _check_stamp(stamp_ns)
        _STAMP.pack_into(self._buffer, len(CDR_LE_HEADER), *divmod(int(stamp_ns), NS_PER_S))
        for field, values in checked.items():
            if self._n:
                self._views[field][:] = values
        return bytes(self._buffer)


def _checked(field: str, values, names: tuple[str, ...]):
    """Return values if they are len(names) finite floats, else raise joint_state_msg's error."""
    if (type(values) is np.ndarray and values.dtype == np.float64 and values.ndim == 1
            and values.shape[0] == len(names) and all(map(math.isfinite, values.tolist()))):
        return values
    return _finite_vector(field, values, len(names), names)


class JointStateCdrReader:
    """
    Parse serialized JointStates laid out with the expected names (module docstring).

    :param names: the joints expected, in the order of the returned arrays.
    :raises MessageError: on duplicate names.
    """

    def __init__(self, names: Sequence[str]) -> None:
        """Serialize the expected name sequence once, to compare it with each message's."""
        self.names = _check_names('expected joint names', names)
        self._n = len(self.names)
        self._block, self._ranges = _names_block(self.names)

    def parse(self, data: bytes) -> Optional[tuple[JointStateArrays, str]]:
        """
        Return the arrays and the frame_id of a message of the accepted layout, else None.

        :param data: the serialized message, encapsulation header included.
        :return: (arrays as :func:`arrays_from_joint_state` returns them with require=(), the
            frame_id), or None: the caller deserializes the message and takes the typed path.
        """
        if data[:2] != CDR_LE_HEADER[:2] or len(data) < 16:
            return None
        payload = memoryview(data)[len(CDR_LE_HEADER):]
        size = len(payload)
        sec, nanosec = _STAMP.unpack_from(payload, 0)
        if not 0 <= nanosec < NS_PER_S:
            return None
        (length,) = _UINT32.unpack_from(payload, 8)
        end = 12 + length
        if length == 0 or end > size or payload[end - 1] != 0:
            return None
        try:
            frame_id = bytes(payload[12:end - 1]).decode('utf-8')
        except UnicodeDecodeError:
            return None
        offset = end + (-end % 4)
        block_end = offset + len(self._block)
        if block_end > size:
            return None
        block = self._block
        for start, stop in self._ranges:
            if payload[offset + start:offset + stop] != block[start:stop]:
                return None
        offset = block_end
        n = self._n
        out = []
        for _ in _FIELDS:
            offset += -offset % 4
            if offset + 4 > size:
                return None
            (count,) = _UINT32.unpack_from(payload, offset)
            offset += 4
            if count == 0:
                out.append(None)
                continue
            if count != n:
                return None
            offset += -offset % 8
            if offset + 8 * n > size:
                return None
            values = payload[offset:offset + 8 * n].cast('d')
            if not all(map(math.isfinite, values)):
                return None
            out.append(np.array(values, dtype=np.float64))
            offset += 8 * n
        return JointStateArrays(stamp_ns=sec * NS_PER_S + nanosec, q=out[0], v=out[1],
                                effort=out[2]), frame_id


def clock_cdr(stamp_ns: int) -> bytes:
    """
    Return a serialized rosgraph_msgs/Clock.

    :param stamp_ns: the simulation time, integer ns in builtin_interfaces/Time's range.
    :return: the CDR bytes, encapsulation header included.
    :raises MessageError: for a stamp out of range.
    """
    _check_stamp(stamp_ns)
    return CDR_LE_HEADER + _STAMP.pack(*divmod(int(stamp_ns), NS_PER_S))


def clock_ns_from_cdr(data: bytes) -> Optional[int]:
    """
    Return the stamp of a serialized rosgraph_msgs/Clock in ns, or None.

    :param data: the CDR bytes, encapsulation header included.
    :return: sec * 1e9 + nanosec; None for a big-endian or truncated buffer or a nanosec of a
        second or more: the caller deserializes the message (the typed path).
    """
    head = len(CDR_LE_HEADER)
    if data[:2] != CDR_LE_HEADER[:2] or len(data) < head + _STAMP.size:
        return None
    sec, nanosec = _STAMP.unpack_from(data, head)
    return sec * NS_PER_S + nanosec if nanosec < NS_PER_S else None


def _check_stamp(stamp_ns) -> None:
    if (isinstance(stamp_ns, bool) or not isinstance(stamp_ns, (int, np.integer))
            or not 0 <= stamp_ns <= _MAX_TIME_NS):
        raise MessageError(f'time {stamp_ns!r} ns is outside builtin_interfaces/Time, '
                           f'expected an integer 0 <= ns <= {_MAX_TIME_NS}')


class Vector3StampedCdrWriter:
    """
    A geometry_msgs/Vector3Stamped with a fixed frame_id; each :meth:`write` refills it.

    :param frame_id: header.frame_id.
    """

    def __init__(self, frame_id: str) -> None:
        """Lay the template out: stamp, frame_id, then x, y, z aligned to 8."""
        payload = bytearray(8)
        padding: list[tuple[int, int]] = []
        _put_string(payload, str(frame_id).encode('utf-8'), padding)
        _pad(payload, 8, padding)
        self._offset = len(CDR_LE_HEADER) + len(payload)
        payload.extend(bytes(24))
        self._buffer = bytearray(CDR_LE_HEADER) + payload
        self._view = np.frombuffer(self._buffer, np.float64, 3, self._offset)
        head = len(CDR_LE_HEADER)
        self.padding = tuple((head + a, head + b) for a, b in padding)
        """The (start, end) ranges of alignment padding in the bytes :meth:`write` returns."""

    def write(self, stamp_ns: int, vector) -> bytes:
        """
        Return the serialized message with this stamp and vector.

        :param stamp_ns: header.stamp, integer ns in builtin_interfaces/Time's range.
        :param vector: x, y, z, finite.
        :return: the CDR bytes, encapsulation header included.
        :raises MessageError: as :func:`~sr4c_contour.ros.conversions.vector3_stamped`.
        """
        values = _finite_vector('vector', vector, 3, ('x', 'y', 'z'))
        _check_stamp(stamp_ns)
        _STAMP.pack_into(self._buffer, len(CDR_LE_HEADER), *divmod(int(stamp_ns), NS_PER_S))
        self._view[:] = values
        return bytes(self._buffer)
