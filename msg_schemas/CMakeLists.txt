cmake_minimum_required(VERSION 3.16)
project(msg_schemas)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

# The PyPI wheels' *__rosidl_generator_pyExport.cmake files name the wheel builder's
# include directories (/opt/python/...), which do not exist here. Point those entries
# at the local Python / NumPy includes. Changes nothing where the paths exist.
function(wfc_fix_wheel_include_dirs)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
  get_property(_targets DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(_t IN LISTS _targets)
    get_target_property(_dirs ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      continue()
    endif()
    set(_new "")
    set(_changed FALSE)
    foreach(_d IN LISTS _dirs)
      if(_d MATCHES "^/opt/python/" AND NOT EXISTS "${_d}")
        set(_changed TRUE)
        if(_d MATCHES "numpy")
          list(APPEND _new ${Python3_NumPy_INCLUDE_DIRS})
        else()
          list(APPEND _new ${Python3_INCLUDE_DIRS})
        endif()
      else()
        list(APPEND _new "${_d}")
      endif()
    endforeach()
    if(_changed)
      list(REMOVE_DUPLICATES _new)
      set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_new}")
    endif()
  endforeach()
endfunction()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/GridState.msg"
  "msg/TurbineGroupState.msg"
  "msg/PowerCommand.msg"
  "msg/KoopmanModel.msg"
  "msg/MpcStatus.msg"
  "msg/IdentificationProgress.msg"
  DEPENDENCIES std_msgs
)
wfc_fix_wheel_include_dirs()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
