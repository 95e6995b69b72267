"""Control: setpoints, gains, estimators, control laws and the controller registry."""
