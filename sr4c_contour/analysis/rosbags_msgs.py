"""
Serialise rclpy messages with rosbags' Jazzy typestore, for writing bags without a live graph.

``rclpy.serialization.serialize_message`` of the PyPI wheels (rclpy 7.1) returns 8 bytes more
than the CDR message (measured: a JointState with one name and one position gives 60 bytes,
rosbags 52, the tail is not zero), and rosbags' reader then refuses the message
("CDR message size mismatch"). Messages that arrive over DDS (what error_logger records) are
not affected. :func:`serialize` converts a message field by field into rosbags' dataclass of
the same type (the field names and types are the ROS interface definition in both) and
serialises that with rosbags, so the bag holds exactly the CDR that DDS carries.
"""

import numpy as np
from rosbags.typesys import get_typestore, Stores
from sr4c_contour.analysis.errors import MessageConversionError

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
_DTYPES = {
    'double': np.float64, 'float': np.float32, 'int8': np.int8, 'uint8': np.uint8,
    'int16': np.int16, 'uint16': np.uint16, 'int32': np.int32, 'uint32': np.uint32,
    'int64': np.int64, 'uint64': np.uint64, 'octet': np.uint8, 'byte': np.uint8,
    'char': np.uint8, 'boolean': np.bool_,
}


def msgtype(msg) -> str:
    """
    Return the ROS 2 type name of an rclpy message, e.g. 'std_msgs/msg/String'.

    :param msg: an rclpy message instance.
    :return: 'package/msg/Type'.
    """
    package = type(msg).__module__.split('.')[0]
    return f'{package}/msg/{type(msg).__name__}'


def _element(kind: str) -> str:
    # 'sequence<double>', 'sequence<double, 3>', 'double[3]' -> 'double'
    if kind.startswith('sequence<'):
        return kind[len('sequence<'):-1].split(',')[0].strip()
    return kind.split('[')[0]


def _full(kind: str) -> str:
    package, name = kind.split('/')
    return f'{package}/msg/{name}'


def to_rosbags(msg):
    """
    Convert an rclpy message into the rosbags dataclass of the same type.

    :param msg: an rclpy message instance.
    :return: the rosbags message.
    :raises MessageConversionError: for a type missing from the Jazzy typestore.
    """
    name = msgtype(msg)
    try:
        cls = TYPESTORE.types[name]
    except KeyError:
        raise MessageConversionError(f'type {name!r} is not in the rosbags Jazzy typestore')
    values = {}
    for field, kind in msg.get_fields_and_field_types().items():
        value = getattr(msg, field)
        element = _element(kind)
        sequence = kind.startswith('sequence<') or '[' in kind
        if '/' in element:
            values[field] = [to_rosbags(v) for v in value] if sequence else to_rosbags(value)
        elif sequence and element in _DTYPES:
            values[field] = np.asarray(value, dtype=_DTYPES[element])
        elif sequence:
            values[field] = [str(v) for v in value]
        elif element in ('octet', 'byte', 'char') and isinstance(value, bytes):
            values[field] = int.from_bytes(value, 'little')
        else:
            values[field] = value
    return cls(**values)


def serialize(msg) -> bytes:
    """
    Serialise an rclpy message to CDR with rosbags.

    :param msg: an rclpy message instance.
    :return: the CDR bytes (what a DDS subscriber with raw=True receives).
    :raises MessageConversionError: for a type missing from the Jazzy typestore.
    """
    return bytes(TYPESTORE.serialize_cdr(to_rosbags(msg), msgtype(msg)))
