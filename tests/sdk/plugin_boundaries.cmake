# The dependency rule of docs/architecture.md, checked: sdk <- domain <- plugins.
#  - a plugin's sources include only their own folder's headers and core's
#    libraries (the SDK, the domain library, util, fit, wmm), never a header of
#    another plugin's folder;
#  - nothing in core/ includes a plugin's header (eval and the CLI use the
#    domain library, never a plugin), tests excepted (*_test.cpp: pipeline tests
#    of a core importer may drive real stages).
# Usage: cmake -DSOURCE_DIR=<repo> -P plugin_boundaries.cmake   (fails listing every violation)
if(NOT SOURCE_DIR)
  message(FATAL_ERROR "pass -DSOURCE_DIR=<repository root>")
endif()

file(GLOB plugin_dirs LIST_DIRECTORIES true "${SOURCE_DIR}/plugins/*")
set(owner_of_header "")  # header file name -> the plugin folder that holds it
foreach(dir IN LISTS plugin_dirs)
  if(NOT IS_DIRECTORY "${dir}")
    continue()
  endif()
  get_filename_component(plugin "${dir}" NAME)
  file(GLOB_RECURSE headers RELATIVE "${dir}" "${dir}/*.h" "${dir}/*.hpp")
  foreach(h IN LISTS headers)
    string(MAKE_C_IDENTIFIER "${h}" key)
    set(owner_${key} "${plugin}")
  endforeach()
endforeach()

set(violations "")
function(check_file file from)  # from: the plugin folder of the file, or "core"
  file(STRINGS "${file}" lines REGEX "^[ \t]*#[ \t]*include[ \t]*\"")
  foreach(line IN LISTS lines)
    string(REGEX REPLACE "^[ \t]*#[ \t]*include[ \t]*\"([^\"]+)\".*" "\\1" inc "${line}")
    string(MAKE_C_IDENTIFIER "${inc}" key)
    if(DEFINED owner_${key} AND NOT owner_${key} STREQUAL from)
      get_filename_component(dir "${file}" DIRECTORY)
      if(NOT EXISTS "${dir}/${inc}")
        file(RELATIVE_PATH rel "${SOURCE_DIR}" "${file}")
        set(violations "${violations}\n  ${rel} includes \"${inc}\" of plugins/${owner_${key}}" PARENT_SCOPE)
      endif()
    endif()
  endforeach()
endfunction()

foreach(dir IN LISTS plugin_dirs)
  if(NOT IS_DIRECTORY "${dir}")
    continue()
  endif()
  get_filename_component(plugin "${dir}" NAME)
  file(GLOB_RECURSE sources "${dir}/*.cpp" "${dir}/*.h" "${dir}/*.hpp")
  foreach(f IN LISTS sources)
    check_file("${f}" "${plugin}")
  endforeach()
endforeach()
file(GLOB_RECURSE core_sources "${SOURCE_DIR}/core/*.cpp" "${SOURCE_DIR}/core/*.h" "${SOURCE_DIR}/core/*.hpp")
foreach(f IN LISTS core_sources)
  if(NOT f MATCHES "_test\\.cpp$|_test_support\\.(h|cpp)$")
    check_file("${f}" "core")
  endif()
endforeach()

if(violations)
  message(FATAL_ERROR "the dependency rule (docs/architecture.md) is broken:${violations}")
endif()
message(STATUS "plugin boundaries: no plugin includes another plugin's headers; core includes none")
