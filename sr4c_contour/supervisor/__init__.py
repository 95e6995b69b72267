"""
The ``graph`` command: the node graph of a scenario's runs, started and supervised from Python.

:mod:`~sr4c_contour.supervisor.plan` checks the scenario and plans the runs,
:mod:`~sr4c_contour.supervisor.graph_nodes` describes the graph (also checked against
``launch/graph.launch.py``), :mod:`~sr4c_contour.supervisor.processes` starts and stops the
node processes, :mod:`~sr4c_contour.supervisor.watch` follows their diagnostics over DDS,
:mod:`~sr4c_contour.supervisor.bag_check` tells whether a bag holds every step,
:mod:`~sr4c_contour.supervisor.verdict` decides what a run's end means,
:mod:`~sr4c_contour.supervisor.timing` does the progress and time arithmetic,
:mod:`~sr4c_contour.supervisor.attempt` follows one attempt of a run from its start to its
verdict, :mod:`~sr4c_contour.supervisor.runner` schedules the attempts,
:mod:`~sr4c_contour.supervisor.cli` is the command line. Not part of ``core``: it starts
processes and uses rclpy; the decisions are plain functions tested without either.
"""
