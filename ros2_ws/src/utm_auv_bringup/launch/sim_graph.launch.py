"""The simulated graph -- plant, speed, heading and depth controllers, mission node -- for
a system ROS 2 Jazzy install:

    ros2 launch utm_auv_bringup sim_graph.launch.py                      # lockstep
    ros2 launch utm_auv_bringup sim_graph.launch.py time_mode:=sim real_time_factor:=2.0
    ros2 launch utm_auv_bringup sim_graph.launch.py time_mode:=realtime mission_file:=/path/m.yaml

The entry scripts stay the main way (scripts/run_mission.py also records the bag, checks
the domain for another graph, supervises the processes and reports); this file starts
the same five nodes with the same parameters files, in the /auv namespace. Record with
``ros2 bag record -s mcap -a``. Arguments: time_mode (lockstep | sim | realtime),
real_time_factor (sim mode), mission_file ('' = the paper mission), duration_s (plant,
0 = the mission's own length is not known here: runs until stopped).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

NAMESPACE = 'auv'
CONTROLLERS = ('speed_controller', 'heading_controller', 'depth_controller')


def _nodes(context):
    mode = LaunchConfiguration('time_mode').perform(context)
    if mode not in ('lockstep', 'sim', 'realtime'):
        raise ValueError(f"time_mode must be lockstep, sim or realtime, not {mode!r}")
    sim_time = mode != 'realtime'
    lockstep = mode == 'lockstep'
    control_share = FindPackageShare('utm_auv_control').perform(context)
    sim_share = FindPackageShare('utm_auv_sim').perform(context)
    controllers_yaml = f'{control_share}/config/controllers.yaml'
    plant_yaml = f'{sim_share}/config/plant.yaml'
    mission_file = LaunchConfiguration('mission_file').perform(context)
    common = {'use_sim_time': sim_time}
    nodes = [Node(package='utm_auv_sim', executable='plant', name='plant',
                  namespace=NAMESPACE, output='screen',
                  parameters=[plant_yaml, {
                      'time_mode': mode,
                      'real_time_factor': float(
                          LaunchConfiguration('real_time_factor').perform(context)),
                      'duration_s': float(LaunchConfiguration('duration_s').perform(context)),
                      **({'faults_file': mission_file} if mission_file else {})}])]
    for name in CONTROLLERS:
        nodes.append(Node(package='utm_auv_control', executable=name, name=name,
                          namespace=NAMESPACE, output='screen',
                          parameters=[controllers_yaml, {**common, 'lockstep': lockstep}]))
    nodes.append(Node(package='utm_auv_control', executable='mission', name='mission',
                      namespace=NAMESPACE, output='screen',
                      parameters=[{**common, 'lockstep': lockstep,
                                   **({'mission_file': mission_file} if mission_file
                                      else {})}]))
    return nodes


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('time_mode', default_value='lockstep',
                              description='lockstep | sim | realtime'),
        DeclareLaunchArgument('real_time_factor', default_value='1.0',
                              description='sim mode: simulated seconds per wall second'),
        DeclareLaunchArgument('mission_file', default_value='',
                              description="mission YAML ('' = the paper mission)"),
        DeclareLaunchArgument('duration_s', default_value='0.0',
                              description='plant: simulated seconds, then stop (0 = run on)'),
        OpaqueFunction(function=_nodes),
    ])
