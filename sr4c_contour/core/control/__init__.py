"""
Control: setpoints, gains, estimators and observers, friction, laws and the registry.

- ``references``: TaskReference (setpoint), ControlOutput and TorqueTerms (command and terms),
  the Controller protocol; ``validation``: input checks and the control errors;
- ``gains``: one Gains dataclass per law, the one home of every gain (fields, ranges, units);
- ``frame_rates``: rates of the path's unit tangent; ``integral``: contour and tangent integrals
  with anti-windup;
- ``task_space``: shared plumbing and task-space inverse dynamics; ``laws/``: one module per law;
- ``registry``: ``controller.type`` -> class, open to user laws;
- ``estimation`` (filtered velocity), ``observer`` (model-based joint observer and DOB),
  ``friction`` (nominal friction model and its file), ``pipeline`` (one control period with
  velocity source, friction feed-forward and disturbance compensation around a law).
"""
