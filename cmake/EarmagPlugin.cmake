# earmag_add_plugin(NAME <name> SOURCES <files...> [LIBS <targets...>] [OUTPUT_DIR <dir>]
#                   [NO_INSTALL] [COMPONENT <install component>])
# Builds libearmag_<name>.so the way every earmag plugin must be built, in this
# tree and out of it (installed with the SDK: find_package(earmag) provides it):
#  - hidden visibility, so the only exported symbol is earmag_plugin_entry
#    (static libraries linked in are hidden too: --exclude-libs,ALL);
#  - -Wl,--no-undefined, so a missing symbol fails the build, not the host;
#  - only the SDK (earmag::sdk: the message types and Fast CDR) and what LIBS
#    adds: plugins never link Fast DDS.
# OUTPUT_DIR defaults to EARMAG_PLUGIN_DIR when set, else <build>/plugins.
# The plugin is installed to <prefix>/lib/earmag/plugins, where an installed
# host looks for it, unless NO_INSTALL (test plugins), in install COMPONENT
# (default "runtime", the component the earmag .deb is made of).
function(earmag_add_plugin)
  cmake_parse_arguments(P "NO_INSTALL" "NAME;OUTPUT_DIR;COMPONENT" "SOURCES;LIBS" ${ARGN})
  if(NOT P_NAME OR NOT P_SOURCES)
    message(FATAL_ERROR "earmag_add_plugin: NAME and SOURCES are required")
  endif()
  set(target earmag_${P_NAME})
  add_library(${target} MODULE ${P_SOURCES})
  if(NOT P_OUTPUT_DIR)
    if(EARMAG_PLUGIN_DIR)
      set(P_OUTPUT_DIR "${EARMAG_PLUGIN_DIR}")
    else()
      set(P_OUTPUT_DIR "${CMAKE_BINARY_DIR}/plugins")
    endif()
  endif()
  set_target_properties(${target} PROPERTIES
    PREFIX "lib"
    OUTPUT_NAME "earmag_${P_NAME}"
    LIBRARY_OUTPUT_DIRECTORY "${P_OUTPUT_DIR}"
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON)
  target_link_options(${target} PRIVATE -Wl,--no-undefined -Wl,--exclude-libs,ALL)
  target_link_libraries(${target} PRIVATE earmag::sdk ${P_LIBS})
  if(TARGET earmag_warnings)  # this tree's warning set; partners bring their own
    target_link_libraries(${target} PRIVATE earmag_warnings)
  endif()
  if(NOT P_NO_INSTALL)
    if(NOT P_COMPONENT)
      set(P_COMPONENT runtime)
    endif()
    install(TARGETS ${target} LIBRARY DESTINATION lib/earmag/plugins COMPONENT ${P_COMPONENT})
  endif()
endfunction()
