cmake_minimum_required(VERSION 3.8)
project(insgps_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/RawImuBlock.msg"
  "msg/SatelliteObservation.msg"
  "msg/ObservationEpoch.msg"
  "msg/GpsEphemeris.msg"
  "msg/KeplerEphemeris.msg"
  "msg/GlonassEphemeris.msg"
  "msg/DualAntennaHeading.msg"
  "msg/InsState.msg"
  "msg/FilterCorrection.msg"
  "msg/ClockModel.msg"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
