cmake_minimum_required(VERSION 3.16)
project(fpj_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/AxisState.msg"
  "msg/ForceTorque.msg"
  "msg/LockstepAck.msg"
  "msg/MpcDiagnostics.msg"
  "msg/PlungeCommand.msg"
  "msg/Setpoint.msg"
  "msg/SpindleCommand.msg"
  "msg/ThermalEstimate.msg"
  "msg/ToolTemperature.msg"
  "msg/WeldJob.msg"
  "msg/WeldStatus.msg"
  "srv/AbortWeld.srv"
  "srv/StartWeld.srv"
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
