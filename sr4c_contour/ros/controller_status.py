"""
The controller node's counters and its diagnostics status, built from them.

The pairing counts what it did with every input
(:data:`~sr4c_contour.core.experiment.controller_pairing.COUNTERS`); :func:`controller_status`
turns the counts, the setpoint buffer's and the clock's state into the DiagnosticStatus level,
summary and values the node publishes about once a second. Any of :data:`BAD_COUNTERS`
(refused inputs, stale states, clock jumps, states that waited for their setpoint) or a
second /clock publisher makes it WARN; a fault (a refused run configuration) makes it ERROR.
"""

from typing import Optional

from diagnostic_msgs.msg import DiagnosticStatus
from sr4c_contour.core.experiment.setpoint_window import SetpointBuffer
from sr4c_contour.ros.node_support import Status

BAD_COUNTERS = ('stale_states', 'rejected_joint_states', 'rejected_setpoints',
                'rejected_path_definitions', 'controller_errors', 'before_window',
                'clock_jumps', 'waited_for_setpoint')


def state_text(fault: Optional[str], has_path: bool, has_stack: bool, answered_ns: int,
               waiting_ns: Optional[int] = None) -> str:
    """
    Say what the controller is doing, for the summary line.

    :param fault: why it stopped commanding, or None.
    :param has_path: a path definition arrived.
    :param has_stack: the controller stack exists (a joint state came after the path).
    :param answered_ns: stamp of the last answered joint state (-1: none).
    :param waiting_ns: stamp of a joint state waiting beyond the setpoint buffer, or None.
    :return: the text.
    """
    if fault is not None:
        return f'FAULT: {fault}'
    if waiting_ns is not None and answered_ns >= 0:
        return (f'waiting for the setpoint of t = {waiting_ns * 1e-9:.6f} s (the trajectory '
                'node is behind)')
    if not has_path:
        return 'waiting for path_definition'
    if not has_stack:
        return 'waiting for joint_states'
    if answered_ns < 0:
        return 'waiting for a setpoint matching a joint state'
    return f'commanding (last answered t = {answered_ns * 1e-9:.6f} s)'


def controller_status(counts: dict[str, int], text: str, fault: Optional[str],
                      buffer: SetpointBuffer, answered_ns: int, sim_time_ns: Optional[int],
                      clock_publishers_max: int, controller_type: str,
                      run_digest: str = '') -> Status:
    """
    Return the controller's diagnostics: level, summary and values.

    :param counts: the counters (``controller_pairing.COUNTERS``).
    :param text: :func:`state_text`.
    :param fault: the fault, or None.
    :param buffer: the setpoint buffer.
    :param answered_ns: stamp of the last answered joint state (-1: none).
    :param sim_time_ns: the guarded sim time, or None before a tick.
    :param clock_publishers_max: most /clock publishers matched at once.
    :param controller_type: the law in use.
    :param run_digest: the digest of the run configuration it started with.
    :return: (level, message, values).
    """
    bad = any(counts[key] for key in BAD_COUNTERS) or clock_publishers_max > 1
    level = DiagnosticStatus.WARN if bad else DiagnosticStatus.OK
    if fault is not None:
        level = DiagnosticStatus.ERROR
    window = buffer.counters
    ahead = -1 if answered_ns < 0 else buffer.ahead_ns(answered_ns)
    values = {**counts, 'setpoints_exact': window.exact,
              'setpoints_interpolated': window.interpolated,
              'setpoints_replaced': window.replaced, 'setpoint_points': window.points,
              'setpoint_ahead_ns': ahead, 'answered_stamp_ns': answered_ns,
              'sim_time_ns': sim_time_ns, 'clock_publishers_max': clock_publishers_max,
              'controller_type': controller_type, 'run_digest': run_digest}
    return level, f'{text}: {counts["commands_sent"]} commands', values
