cmake_minimum_required(VERSION 3.8)
project(utm_auv_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/CompassHeading.msg"
  "msg/Inclinometer.msg"
  "msg/DvlVelocity.msg"
  "msg/PropellerSpeed.msg"
  "msg/PropellerCommand.msg"
  "msg/FinCommand.msg"
  "msg/FinAngles.msg"
  "msg/Setpoint.msg"
  "msg/ControllerState.msg"
  "msg/MissionStatus.msg"
  "msg/GuidanceState.msg"
  "srv/InjectFault.srv"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
