"""
Issue 25, items 2 and 2b on the real graph: one commander per run, one configuration per run.

trajectory, robot_sim and controller run as processes (lockstep). A second controller
(``-r __node:=controller2``), started with the first or mid-run, used to mix its commands into
the run (up to 1.5 commands per step in the bag) while robot_sim reported 'run complete' and
exited 0: now robot_sim obeys the first commander, refuses and counts the other's commands,
and exits 4 ('run NOT a result'). Nodes started with two runs' parameter files (robot_sim
realistic, the others ideal) used to run to completion under the ideal run's experiment_config:
now robot_sim refuses (exit 2, the settings that differ), and a controller of another run than
the trajectory node's refuses to command (exit 2).
"""

GRAPH_START_TIMEOUT_S = 60.0  # interpreter re-exec, imports, path check and discovery
GRAPH_RUN_TIMEOUT_S = 180.0   # a few thousand lockstep steps on a loaded machine
EXIT_TIMEOUT_S = 15.0
EXIT_CONTESTED = 4
DIAGNOSTICS = {'diagnostics_period_s': 0.1}
GATED = {**DIAGNOSTICS, 'min_error_subscribers': 1}


def start_graph(start_node, params, controllers=('controller',), sim_params=None):
    """Start trajectory, robot_sim and the controllers; return {name: NodeProcess}."""
    args = ['--ros-args', '--params-file', str(params)]
    nodes = {'trajectory': start_node('trajectory', args),
             'robot_sim': start_node('robot_sim', ['--ros-args', '--params-file',
                                                   str(sim_params or params)])}
    for name in controllers:
        nodes[name] = start_node('controller', [*args, '-r', f'__node:={name}'])
    return nodes


def logs(nodes) -> str:
    """Return every node's output."""
    return '\n'.join(n.output() for n in nodes.values())


def test_a_second_controller_started_with_the_first_is_refused(start_node, graph_watch,
                                                               spin_until, run_params):
    """Both answer every state: robot_sim obeys one, refuses the other, exits 4."""
    watch, executor = graph_watch
    # 2 s of sim time, so that the other controller's commands reach robot_sim while it steps
    params = run_params(duration_s=2.0, nodes={'robot_sim': DIAGNOSTICS,
                                               'trajectory': DIAGNOSTICS, 'controller': GATED,
                                               'controller2': GATED})
    nodes = start_graph(start_node, params, ('controller', 'controller2'))
    sim = nodes['robot_sim']
    # both controllers have their path and its compiled step (under load one may take a
    # minute), so both answer from the first state on
    assert spin_until(executor, lambda: not sim.alive() or (
        watch.value('/robot_sim', 'state') == 'startup'
        and all(watch.value(name, 'path_ready') == 'True'
                for name in ('/controller', '/controller2'))
        and int(watch.value('/robot_sim', 'command_publishers_max', '0')) >= 2),
        GRAPH_RUN_TIMEOUT_S), \
        logs(nodes)
    watch.open_gate()
    assert spin_until(executor, lambda: not sim.alive(), GRAPH_RUN_TIMEOUT_S), logs(nodes)
    assert sim.wait(EXIT_TIMEOUT_S) == EXIT_CONTESTED, logs(nodes)
    output = sim.output()
    assert 'run NOT a result, it had a second commander' in output, output
    assert 'refused a command from' in output and "'sender=/controller" in output, output
    assert spin_until(executor, lambda: watch.value('/robot_sim', 'state') == 'done',
                      GRAPH_START_TIMEOUT_S), watch.status
    simulation = watch.status['/robot_sim']
    assert int(simulation['foreign_commands']) > 0, simulation
    assert simulation['commander'].startswith('sender=/controller'), simulation
    assert simulation['contested'] == 'True', simulation


def test_a_second_controller_started_mid_run_is_refused(start_node, graph_watch, spin_until,
                                                        run_params):
    """controller2 joins at step 100 of 10101: robot_sim sees it, keeps its commander, exits 4."""
    watch, executor = graph_watch
    # 10 s of sim time (a 30 mm lemniscate): controller2's interpreter took 3.7 s to start on a
    # quiet machine, where a 2 s run had ended before robot_sim could see it
    params = run_params(duration_s=10.0, path__a_mm=30.0,
                        nodes={'robot_sim': DIAGNOSTICS, 'trajectory': DIAGNOSTICS,
                               'controller': GATED, 'controller2': DIAGNOSTICS})
    nodes = start_graph(start_node, params)
    sim = nodes['robot_sim']
    assert spin_until(executor, lambda: not sim.alive() or (
        watch.value('/robot_sim', 'state') == 'startup' and '/controller' in watch.status),
        GRAPH_START_TIMEOUT_S), logs(nodes)
    watch.open_gate()
    assert spin_until(executor, lambda: not sim.alive() or int(
        watch.value('/robot_sim', 'steps', '0')) >= 100, GRAPH_RUN_TIMEOUT_S), logs(nodes)
    args = ['--ros-args', '--params-file', str(params), '-r', '__node:=controller2']
    nodes['controller2'] = start_node('controller', args)
    assert spin_until(executor, lambda: not sim.alive() or int(
        watch.value('/robot_sim', 'command_publishers_max', '0')) >= 2, GRAPH_RUN_TIMEOUT_S), \
        logs(nodes)
    assert sim.alive() and watch.value('/robot_sim', 'state') == 'running', logs(nodes)
    assert spin_until(executor, lambda: not sim.alive(), GRAPH_RUN_TIMEOUT_S), logs(nodes)
    assert sim.wait(EXIT_TIMEOUT_S) == EXIT_CONTESTED, logs(nodes)
    output = sim.output()
    assert 'run NOT a result, it had a second commander' in output, output
    assert "commanded by '/controller'" in output, output


def test_robot_sim_of_another_run_refuses_to_step(start_node, run_params):
    """robot_sim realistic, trajectory and controller ideal: exit 2, naming plant.preset."""
    ideal = run_params('ideal.yaml', nodes={'controller': DIAGNOSTICS})
    realistic = run_params('realistic.yaml', run='nurbs_realistic')
    nodes = start_graph(start_node, ideal, sim_params=realistic)
    sim = nodes['robot_sim']
    assert sim.wait(GRAPH_RUN_TIMEOUT_S) == 2, logs(nodes)
    output = sim.output()
    assert 'mixed configuration' in output and "plant.preset: 'ideal' there, 'realistic' " \
        'here' in output, output
    assert 'run FAILED: 0/' in output, output  # not one step


def test_a_controller_of_another_run_refuses_to_command(start_node, run_params):
    """
    The controller realistic, trajectory and robot_sim ideal: the controller exits 2, no step runs.

    Two checks race, each enough on its own: the controller refuses once the latched
    experiment_config reaches it, and robot_sim refuses a command whose run digest is not its
    own. If the controller's first joint state comes before the latched message (its input
    thread takes states, the executor latched topics), its one command is refused by robot_sim
    (exit 2); otherwise no command comes and robot_sim's start-up times out (exit 1).
    """
    ideal = run_params('ideal.yaml', nodes={'robot_sim': {'startup_timeout_s': 20.0}})
    realistic = run_params('realistic.yaml', run='nurbs_realistic')
    args = ['--ros-args', '--params-file', str(ideal)]
    nodes = {'trajectory': start_node('trajectory', args),
             'robot_sim': start_node('robot_sim', args),
             'controller': start_node('controller', ['--ros-args', '--params-file',
                                                     str(realistic)])}
    controller = nodes['controller']
    assert controller.wait(GRAPH_RUN_TIMEOUT_S) == 2, logs(nodes)
    output = controller.output()
    assert 'refusing to command: experiment_config describes run' in output, output
    assert "plant.preset: 'ideal' there, 'realistic' here" in output, output
    sim = nodes['robot_sim']
    code = sim.wait(GRAPH_RUN_TIMEOUT_S)
    if code == 1:  # no command came: start-up time-out
        assert 'no valid command for step 0' in sim.output(), logs(nodes)
    else:  # the controller's command came first: robot_sim refused it, as another run's
        assert code == 2, logs(nodes)
        assert "mixed configuration: refusing the commands of 'sender=/controller" in \
            sim.output(), logs(nodes)
    assert 'run FAILED: 0/' in sim.output(), logs(nodes)  # not one step either way
