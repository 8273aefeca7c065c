# Included by the message packages that `turtlescout ros build-msgs` builds
# (turtlescout/ros/create_msgs.py copies this file into each package's build copy).
#
# The PyPI wheels (manylinux builds) export their *__rosidl_generator_py targets with the
# wheel builder's Python and NumPy include folders (/opt/python/cp3XX-cp3XX/...), which do
# not exist here, and CMake refuses to generate a build with them. Drop the include folders
# that do not exist from every imported target: rosidl_generator_py finds this Python's
# and NumPy's headers itself.
get_directory_property(_imported IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  get_target_property(_includes ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_includes)
    set(_kept "")
    foreach(_dir IN LISTS _includes)
      if(_dir MATCHES "^\\$<" OR EXISTS "${_dir}")
        list(APPEND _kept "${_dir}")
      endif()
    endforeach()
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
  endif()
endforeach()
