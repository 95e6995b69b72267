"""diagnostic_msgs/DiagnosticArray: one status per message, values written plainly."""

from typing import Any, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sr4c_contour.core.errors import format_value
from sr4c_contour.ros.conversions.base import _stamp, Stamp


HARDWARE_ID = 'sr4c_contour'


def diagnostics_msg(name: str, level: bytes, message: str, values: Mapping[str, Any], *,
                    stamp: Stamp) -> DiagnosticArray:
    """
    Build a one-status diagnostic_msgs/DiagnosticArray.

    :param name: status name, ``<node>: <role>``.
    :param level: DiagnosticStatus.OK, WARN or ERROR.
    :param message: summary.
    :param values: counters and other values; strings as they are, numbers written plainly
        (``nan``, not ``np.float64(nan)``).
    :param stamp: header.stamp, Time or integer ns.
    :return: the message.
    """
    status = DiagnosticStatus()
    status.level = level
    status.name = name
    status.hardware_id = HARDWARE_ID
    status.message = message
    status.values = [KeyValue(key=str(key), value=value if isinstance(value, str)
                              else format_value(value)) for key, value in values.items()]
    msg = DiagnosticArray()
    msg.header.stamp = _stamp(stamp)
    msg.status = [status]
    return msg


def diagnostics_values(msg: DiagnosticArray) -> dict[str, dict[str, Any]]:
    """
    Return the statuses of a DiagnosticArray by name.

    :param msg: the message (or a rosbags / mcap_ros2 equivalent, whose level is an int).
    :return: status name -> ``{'level': int, 'message': str, 'values': {key: value}}``.
    """
    statuses = {}
    for status in msg.status:
        level = status.level
        level = int.from_bytes(level, 'little') if isinstance(level, bytes) else int(level)
        statuses[str(status.name)] = {
            'level': level, 'message': str(status.message),
            'values': {str(kv.key): str(kv.value) for kv in status.values}}
    return statuses
