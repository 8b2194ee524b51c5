# The ros-jazzy-* wheels are built in a manylinux container, and their exported
# <pkg>__rosidl_generator_py targets name that container's Python and NumPy include directories
# (/opt/python/...), which do not exist here. CMake refuses imported targets with missing include
# directories at generate time, after the whole CMakeLists has run, so we rewrite them in place:
# every missing /opt/python/... entry is replaced by this machine's Python and NumPy include dirs.
function(fix_ros_wheel_imported_includes)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
  get_directory_property(targets IMPORTED_TARGETS)
  foreach(target IN LISTS targets)
    get_target_property(dirs ${target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT dirs)
      continue()
    endif()
    set(fixed "")
    set(changed FALSE)
    foreach(dir IN LISTS dirs)
      if(dir MATCHES "^/opt/python/" AND NOT EXISTS "${dir}")
        set(changed TRUE)
      else()
        list(APPEND fixed "${dir}")
      endif()
    endforeach()
    if(changed)
      list(APPEND fixed ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
      list(REMOVE_DUPLICATES fixed)
      set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${fixed}")
    endif()
  endforeach()
endfunction()
