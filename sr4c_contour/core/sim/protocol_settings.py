"""The settings of one run of the stepping protocol (mode, rate, length, timeouts)."""

from dataclasses import dataclass
import enum
import math

from sr4c_contour.core.errors import SimError


class Mode(enum.StrEnum):
    """How the simulator advances."""

    LOCKSTEP = 'lockstep'
    REALTIME = 'realtime'


class ProtocolConfigError(SimError):
    """A protocol setting is out of its range; the message names it."""


@dataclass(frozen=True)
class ProtocolSettings:
    """The settings of one run of the protocol (times in integer ns of wall time)."""

    mode: Mode
    control_hz: int
    n_steps: int
    command_timeout_ns: int
    startup_timeout_ns: int
    republish_ns: int
    max_command_age_s: float

    def __post_init__(self) -> None:
        """
        Refuse settings the protocol cannot run with.

        :raises ProtocolConfigError: naming the setting and its range.
        """
        if not isinstance(self.mode, Mode):
            raise ProtocolConfigError(f'mode = {self.mode!r}; expected one of '
                                      f'{", ".join(m.value for m in Mode)}')
        for name, low in (('control_hz', 1), ('n_steps', 1), ('command_timeout_ns', 1),
                          ('startup_timeout_ns', 1), ('republish_ns', 1)):
            value = getattr(self, name)
            if not isinstance(value, int) or value < low:
                raise ProtocolConfigError(f'{name} = {value!r}; expected an integer >= {low}')
        if not (math.isfinite(self.max_command_age_s) and self.max_command_age_s > 0.0):
            raise ProtocolConfigError(f'max_command_age_s = {self.max_command_age_s!r}; '
                                      'expected a finite number > 0')
