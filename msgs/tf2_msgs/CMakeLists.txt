cmake_minimum_required(VERSION 3.20)
# The package name makes the DDS type name: tf2_msgs::msg::dds_::TFMessage_, the one a ROS 2 tf2
# stack publishes on /tf and /tf_static. Built by scripts/build_msgs.sh into the project venv.
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

# The PyPI wheels' exported *__rosidl_generator_py targets name the include directories of the
# machine that built them (/opt/python/cp311-cp311/..., a manylinux image), which do not exist
# here; CMake refuses to generate with them. Our own target gets this Python's headers and NumPy's
# from find_package(Python3) in rosidl_generator_py, so drop the directories that do not exist.
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_dirs)
    set(_kept "")
    foreach(_dir IN LISTS _dirs)
      if(NOT IS_ABSOLUTE "${_dir}" OR EXISTS "${_dir}")
        list(APPEND _kept "${_dir}")
      endif()
    endforeach()
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
