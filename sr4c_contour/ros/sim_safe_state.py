"""
robot_sim's safe state: the brake torque, and the lockstep stepping once the commands stopped.

After the command timeout robot_sim applies gravity compensation plus joint damping on the
true state (:func:`sr4c_contour.core.sim.brake.safe_torque`, as a drive-level brake), the
damping fixed at the configuration where braking starts. In lockstep nothing else advances
the simulation then, so :class:`SafeStepping` steps it on a wall-clock timer, in chunks of
``SAFE_CHUNK_S`` so that diagnostics and signals still get through, paced by
``safe_state_real_time_factor`` (0: as fast as it goes). A timer, not a guard condition:
rclpy's EventsExecutor refuses guard conditions, and the node then could not run on it.
"""

import time
from typing import Callable, Optional

import numpy as np
from rclpy.node import Node
from sr4c_contour.core.sim.brake import brake_damping, safe_torque
from sr4c_contour.core.sim.protocol import StepProtocol
from sr4c_contour.core.sim.protocol_states import Outcome
from sr4c_contour.core.sim.step_time import NS_PER_S

SAFE_CHUNK_S = 0.005
"""Wall time of safe-state stepping per callback before the executor runs other callbacks."""
SAFE_TRIGGER_S = 1e-4
"""Period of the safe-state timer when it is not paced (safe_state_real_time_factor 0) [s,
wall]: the next chunk starts right after diagnostics and signals got through."""


class SafeBrake:
    """
    The brake torque of the safe state, a callable (q, v) -> tau for the step protocol.

    :param model: the robot model (gravity and mass matrix).
    :param time_constant_s: the brake's time constant (brake_damping).
    """

    def __init__(self, model, time_constant_s: float) -> None:
        """Keep the model; the damping is fixed at the first call (where braking starts)."""
        self._model = model
        self._time_constant_s = time_constant_s
        self._damping: Optional[np.ndarray] = None

    def __call__(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Return the safe torque at (q, v)."""
        if self._damping is None:
            self._damping = brake_damping(self._model, q, self._time_constant_s)
        return safe_torque(self._model, q, v, self._damping)


class SafeStepping:
    """
    Step the lockstep safe state on a wall-clock timer (module docstring).

    :param node: the node the timer belongs to.
    :param protocol: the step protocol in its safe state.
    :param dt_s: the control period [s, sim].
    :param factor: safe_state_real_time_factor (0: unpaced).
    :param handle: the node's reaction to each outcome (publishes the step).
    :param clock: the wall clock of the timer.
    """

    def __init__(self, node: Node, protocol: StepProtocol, dt_s: float, factor: float,
                 handle: Callable[[Outcome], None], clock) -> None:
        """Start the timer: one wake-up per step at the paced rate, or the next chunk at once."""
        self._protocol = protocol
        self._factor = factor
        self._handle = handle
        self._step_ns = dt_s * NS_PER_S
        self._start = (protocol.k, time.monotonic_ns())
        period_s = dt_s / factor if factor > 0.0 else SAFE_TRIGGER_S
        self.timer = node.create_timer(period_s, self._on_timer, clock=clock)

    def _on_timer(self) -> None:
        """Step up to the pace, for at most SAFE_CHUNK_S per call (a late one catches up)."""
        step0, wall0_ns = self._start
        deadline = time.monotonic_ns() + int(SAFE_CHUNK_S * NS_PER_S)
        protocol = self._protocol
        while True:
            now = time.monotonic_ns()
            if (self._factor > 0.0
                    and (protocol.k - step0) * self._step_ns >= (now - wall0_ns) * self._factor):
                return  # on schedule
            outcome = protocol.safe_step(now)
            self._handle(outcome)
            if outcome is not Outcome.NEW_STEP:
                self.timer.cancel()
                return
            if now >= deadline:
                return
