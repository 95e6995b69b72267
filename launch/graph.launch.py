"""
The node graph of one run for ``ros2 launch`` on a ROS 2 Jazzy install.

    ros2 run sr4c_contour experiment --emit-ros-params RUN /tmp/run.yaml   # any run of a scenario
    ros2 launch sr4c_contour graph.launch.py params_file:=/tmp/run.yaml bag_path:=/tmp/bag
    ros2 run sr4c_contour analyze /tmp/bag     # after robot_sim exited and the launch was stopped

The same graph as the ``graph`` command's (``sr4c_contour/supervisor/graph_nodes.py``, which
``test/supervisor/test_launch_file.py`` checks this file against): error_logger, trajectory,
robot_sim and controller, each loading the run's parameter file, with the same parameters on
top; what only the supervisor sets (robot_sim holding step 0 until it releases it) is left
out. When robot_sim has run its last step it exits, and the launch ends (the recorder closes
its bag on the shutdown's SIGINT).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    """Return the graph: four nodes, the parameter file and the bag path as arguments."""
    params_file = LaunchConfiguration('params_file')
    bag_path = LaunchConfiguration('bag_path')
    robot_sim = Node(package='sr4c_contour', executable='robot_sim', name='robot_sim',
                     output='screen', remappings=[],
                     parameters=[params_file, {'use_sim_time': False}])
    return LaunchDescription([
        DeclareLaunchArgument('params_file', description="the run's ROS parameter file "
                              '(experiment --emit-ros-params RUN FILE)'),
        DeclareLaunchArgument('bag_path', description='the bag directory to create'),
        Node(package='sr4c_contour', executable='error_logger', name='error_logger',
             output='screen', remappings=[],
             parameters=[params_file, {'use_sim_time': True, 'bag_path': bag_path}]),
        Node(package='sr4c_contour', executable='trajectory', name='trajectory',
             output='screen', remappings=[],
             parameters=[params_file, {'use_sim_time': True}]),
        robot_sim,
        Node(package='sr4c_contour', executable='controller', name='controller',
             output='screen', remappings=[],
             parameters=[params_file, {'use_sim_time': True, 'min_error_subscribers': 1}]),
        RegisterEventHandler(OnProcessExit(target_action=robot_sim,
                                           on_exit=[EmitEvent(event=Shutdown())])),
    ])
