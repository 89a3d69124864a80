# earmag_add_plugin(NAME <name> SOURCES <files...> [LIBS <targets...>] [OUTPUT_DIR <dir>])
# Builds libearmag_<name>.so the way every earmag plugin must be built:
#  - hidden visibility, so the only exported symbol is earmag_plugin_entry
#    (static libraries linked in are hidden too: --exclude-libs,ALL);
#  - -Wl,--no-undefined, so a missing symbol fails the build, not the host;
#  - only the SDK, the message types and Fast CDR: plugins never link Fast DDS.
function(earmag_add_plugin)
  cmake_parse_arguments(P "" "NAME;OUTPUT_DIR" "SOURCES;LIBS" ${ARGN})
  set(target earmag_${P_NAME})
  add_library(${target} MODULE ${P_SOURCES})
  if(NOT P_OUTPUT_DIR)
    set(P_OUTPUT_DIR "${EARMAG_PLUGIN_DIR}")
  endif()
  set_target_properties(${target} PROPERTIES
    PREFIX "lib"
    OUTPUT_NAME "earmag_${P_NAME}"
    LIBRARY_OUTPUT_DIRECTORY "${P_OUTPUT_DIR}"
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON)
  target_link_options(${target} PRIVATE -Wl,--no-undefined -Wl,--exclude-libs,ALL)
  target_link_libraries(${target} PRIVATE earmag_plugin_sdk earmag_warnings ${P_LIBS})
  install(TARGETS ${target} LIBRARY DESTINATION lib/earmag/plugins)
endfunction()
