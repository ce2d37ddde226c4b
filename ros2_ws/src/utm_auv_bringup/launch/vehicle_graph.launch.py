"""The onboard graph of a real vehicle -- speed, heading and depth controllers and the
mission node, on the wall clock, without the simulator -- for a system ROS 2 Jazzy
install. The sensor drivers publish sensors/* under /auv (see the README's topic table)
and must be named in the nodes' ``trusted_sources`` (default: a node called ``plant``):

    ros2 launch utm_auv_bringup vehicle_graph.launch.py mission_file:=/path/mission.yaml \\
        sensor_source:=sensor_drivers

Arguments: mission_file ('' = the paper mission), sensor_source (the node name that
publishes sensors/*), autostart (false: the mission waits for the mission/start service).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

NAMESPACE = 'auv'
CONTROLLERS = ('speed_controller', 'heading_controller', 'depth_controller')


def _nodes(context):
    control_share = FindPackageShare('utm_auv_control').perform(context)
    controllers_yaml = f'{control_share}/config/controllers.yaml'
    source = LaunchConfiguration('sensor_source').perform(context)
    mission_file = LaunchConfiguration('mission_file').perform(context)
    autostart = LaunchConfiguration('autostart').perform(context).lower() == 'true'
    trusted = [f'sensors/*={source}', 'setpoint/*=mission', 'safety/stage=mission']
    mission_trusted = [f'sensors/*={source}', 'cmd/propeller=speed_controller']
    nodes = [Node(package='utm_auv_control', executable=name, name=name,
                  namespace=NAMESPACE, output='screen',
                  parameters=[controllers_yaml, {'use_sim_time': False,
                                                 'trusted_sources': trusted}])
             for name in CONTROLLERS]
    nodes.append(Node(package='utm_auv_control', executable='mission', name='mission',
                      namespace=NAMESPACE, output='screen',
                      parameters=[{'use_sim_time': False, 'autostart': autostart,
                                   'trusted_sources': mission_trusted,
                                   **({'mission_file': mission_file} if mission_file
                                      else {})}]))
    return nodes


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('mission_file', default_value='',
                              description="mission YAML ('' = the paper mission)"),
        DeclareLaunchArgument('sensor_source', default_value='plant',
                              description='name of the node that publishes sensors/*'),
        DeclareLaunchArgument('autostart', default_value='false',
                              description='start the mission at once (false: mission/start)'),
        OpaqueFunction(function=_nodes),
    ])
