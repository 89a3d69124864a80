# The installed SDK: find_package(earmag 2.x) gives earmag::sdk (the plugin SDK,
# the message types), earmag::domain and earmag::domain_msgs (the domain
# library), the stage test harness (header-only, earmag/testing/) and
# earmag_add_plugin. Layout under the prefix:
#   include/earmag/{plugin_abi.h,plugin.hpp,messages.hpp,msg/,domain/,testing/}
#   include/earmag/{wmm,util}/   the WMM and the result type the domain library uses
#   lib/libearmag_{plugin_sdk,msgs,domain,domain_msgs,wmm}.a   (static, PIC, hidden)
#   lib/cmake/earmag/   the package: config, version, targets, EarmagPlugin.cmake
#   lib/pkgconfig/earmag-sdk.pc
#   lib/earmag/plugins/ the plugins an installed host loads by name
# Compatibility (docs/plugins.md, "Compatibility"): a plugin built against 2.x
# loads in any host of the same plugin ABI; the package version's major follows
# releases that change what a plugin must be rebuilt for.
include(CMakePackageConfigHelpers)

install(TARGETS earmag_sdk earmag_sdk_headers earmag_plugin_sdk earmag_msgs
                earmag_domain earmag_domain_msgs earmag_wmm earmag_util_headers
  EXPORT earmagTargets
  ARCHIVE DESTINATION lib COMPONENT dev
  INCLUDES DESTINATION include)
install(EXPORT earmagTargets NAMESPACE earmag:: DESTINATION lib/cmake/earmag COMPONENT dev)

# The plugin ABI version, read from the one place it is declared.
file(STRINGS core/sdk/include/earmag/plugin_abi.h abi_line REGEX "#define EARMAG_PLUGIN_ABI_VERSION ")
string(REGEX REPLACE ".*VERSION ([0-9]+)u.*" "\\1" EARMAG_PLUGIN_ABI_VERSION_FOR_PACKAGE "${abi_line}")
configure_package_config_file(cmake/earmagConfig.cmake.in
  "${CMAKE_BINARY_DIR}/package/earmagConfig.cmake"
  INSTALL_DESTINATION lib/cmake/earmag)
write_basic_package_version_file("${CMAKE_BINARY_DIR}/package/earmagConfigVersion.cmake"
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion)
install(FILES "${CMAKE_BINARY_DIR}/package/earmagConfig.cmake"
              "${CMAKE_BINARY_DIR}/package/earmagConfigVersion.cmake"
              cmake/EarmagPlugin.cmake
  DESTINATION lib/cmake/earmag COMPONENT dev)

configure_file(cmake/earmag-sdk.pc.in "${CMAKE_BINARY_DIR}/package/earmag-sdk.pc" @ONLY)
install(FILES "${CMAKE_BINARY_DIR}/package/earmag-sdk.pc" DESTINATION lib/pkgconfig COMPONENT dev)
