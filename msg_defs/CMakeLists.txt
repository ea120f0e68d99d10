cmake_minimum_required(VERSION 3.8)
project(fes_sim_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Stimulation.msg"
  "msg/MuscleStates.msg"
  "msg/StepPermit.msg"
  "msg/StepAck.msg"
  "msg/RunState.msg"
  "msg/Cycling.msg"
  "msg/Emg.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
