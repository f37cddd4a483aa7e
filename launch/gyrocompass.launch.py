"""The simulated gyrocompass and its stability monitor, optionally recorded.

    ros2 launch gyrocompass_sim gyrocompass.launch.py [params_file:=FILE] [use_sim_time:=true|false]
        [namespace:=NS] [record:=true|false] [output:=DIR]

* ``gyrocompass_node`` with the parameters of ``params_file`` (default: the package's
  ``config/default.yaml``); it publishes ``/clock`` with the simulation time;
* ``stability_node``, on simulation time unless ``use_sim_time:=false``;
* with ``record:=true``, ``recorder_node`` writing the bag ``output`` (default: a
  ``rosbag2_<date>-<time>`` directory in the working directory), on simulation time
  unless ``use_sim_time:=false``, storing the parameters of this launch's gyrocompass_node;
* every node under ``namespace`` (default: none). The package's files name their section
  ``/**/gyrocompass_node``, which applies in every namespace. A section of ``params_file``
  that names its node without a leading slash (``gyrocompass_node:``) is read as relative to
  ``namespace``, so such a file configures a compass under any namespace too; sections with
  an absolute name or a wildcard (``/**``) apply as written.

``gyrocompass.launch.xml`` is the same launch description in XML, except that its
``params_file`` is passed as it is (a plain ROS 2 parameter file under a namespace: its
sections must name ``/NS/gyrocompass_node`` or ``/**/gyrocompass_node``).
"""

import tempfile

import yaml
from launch.actions import DeclareLaunchArgument, GroupAction, OpaqueFunction, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node, PushRosNamespace
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription

ARGUMENTS = (
    ('params_file', PathJoinSubstitution([FindPackageShare('gyrocompass_sim'), 'config', 'default.yaml']),
     'parameter file of gyrocompass_node'),
    ('use_sim_time', 'true', 'stability_node and recorder_node follow /clock from gyrocompass_node'),
    ('namespace', '', 'namespace of every node'),
    ('record', 'false', 'also run recorder_node'),
    ('output', '', "recorder_node's bag directory (empty: rosbag2_<date>-<time> in the working directory)"),
)


def params_under_namespace(path: str, namespace: str) -> str:
    """``path``, or a copy of it whose relative node names are prefixed with ``namespace``."""
    namespace = namespace.strip('/')
    if not namespace:
        return path
    try:
        with open(path, 'rb') as f:
            sections = yaml.safe_load(f)
    except (OSError, yaml.YAMLError):
        sections = None  # not UTF-8 YAML text (yaml's reader checks the encoding)
    if not isinstance(sections, dict):
        return path  # not a parameter file: the node says so itself, in one line
    moved = {(key if str(key).startswith('/') else f'/{namespace}/{key}'): value for key, value in sections.items()}
    with tempfile.NamedTemporaryFile('w', prefix='gyrocompass_params_', suffix='.yaml', delete=False) as f:
        yaml.safe_dump(moved, f)
    return f.name


def gyrocompass_node(context):
    path = params_under_namespace(LaunchConfiguration('params_file').perform(context),
                                  LaunchConfiguration('namespace').perform(context))
    return [Node(package='gyrocompass_sim', executable='gyrocompass_node', name='gyrocompass_node',
                 parameters=[path], output='screen')]


def generate_launch_description() -> LaunchDescription:
    use_sim_time = LaunchConfiguration('use_sim_time')
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=text) for name, default, text in ARGUMENTS),
        # The nodes end when ros2 launch does, even on a SIGTERM, after which it stops none of them.
        SetEnvironmentVariable('GYROCOMPASS_SIM_EXIT_WITH_PARENT', '1'),
        GroupAction([
            PushRosNamespace(LaunchConfiguration('namespace')),
            OpaqueFunction(function=gyrocompass_node),
            Node(package='gyrocompass_sim', executable='stability_node', name='stability_node',
                 parameters=[{'use_sim_time': use_sim_time}], output='screen'),
            Node(package='gyrocompass_sim', executable='recorder_node', name='recorder_node',
                 parameters=[{'use_sim_time': use_sim_time, 'output': LaunchConfiguration('output'),
                              'config_node': PythonExpression(
                                  ["'/", LaunchConfiguration('namespace'), "/gyrocompass_node'.replace('//', '/')"])}],
                 output='screen', condition=IfCondition(LaunchConfiguration('record'))),
        ]),
    ])
