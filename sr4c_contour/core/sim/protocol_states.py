"""
What the stepping protocol reports: its states, how a run ended, what the node does next.

The protocol itself is :class:`~sr4c_contour.core.sim.protocol.StepProtocol`.
"""

from dataclasses import dataclass
import enum

import numpy as np


class SimState(enum.StrEnum):
    """Where the simulator is in its run."""

    STARTUP = 'startup'
    RUNNING = 'running'
    SAFE_STATE = 'safe_state'
    DONE = 'done'
    FAILED = 'failed'


class RunOutcome(enum.StrEnum):
    """How a finished run ended (None while it runs)."""

    COMPLETE = 'complete'
    SAFE_STATE = 'safe_state'
    FAILED = 'failed'


class Outcome(enum.Enum):
    """What the node does after an event."""

    NONE = 'none'
    NEW_STEP = 'new_step'        # a new step is prepared: publish it
    REPUBLISH = 'republish'      # publish step 0 again (start-up)
    ENDED = 'ended'              # the run ended (see state and outcome)


class NoticeKind(enum.Enum):
    """Events the node reports or acts on."""

    RUN_STARTED = 'run_started'  # first valid command; in real time: start the tick timer
    SAFE_STATE = 'safe_state'    # entered the safe state; in lockstep: start safe stepping
    FAILED = 'failed'            # the run failed (the text says why)


@dataclass(frozen=True)
class Notice:
    """One event for the node: its kind, the step it happened at, and a sentence."""

    kind: NoticeKind
    step: int
    text: str


@dataclass(frozen=True)
class StepSample:
    """What the simulator publishes for step k (copies; SI units)."""

    k: int
    stamp_ns: int
    q: np.ndarray
    v: np.ndarray
    applied_torque_nm: np.ndarray
    q_measured: np.ndarray
