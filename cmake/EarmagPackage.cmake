# The Debian packages (issue 15): `cpack -G DEB` in the build directory, or
# scripts/package.sh, writes
#   earmag_<version>_<arch>.deb      the CLI and host (/usr/bin/earmag), the shipped
#                                    plugins (/usr/lib/earmag/plugins), the DDS profiles
#                                    (/usr/share/earmag/profiles), the service config
#                                    /etc/earmag/gateway.yaml (a conffile) and the
#                                    systemd unit /lib/systemd/system/earmag.service
#   earmag-dev_<version>_<arch>.deb  the partner SDK (headers, static libraries, the
#                                    CMake package, pkg-config), docs/plugins.md
# Install components: `runtime` and `service` make earmag, `dev` makes
# earmag-dev. `service` (the /etc config and the unit, absolute paths) is
# EXCLUDE_FROM_ALL: `cmake --install build --prefix P` never writes into /etc.
# The runtime's shared-library dependencies come from dpkg-shlibdeps.

# The installed service config: deploy/gateway.yaml with calibrations and
# interference models kept in the unit's StateDirectory (/var/lib/earmag),
# so a restart republishes what was learnt.
file(READ "${PROJECT_SOURCE_DIR}/deploy/gateway.yaml" _earmag_gateway)
string(REGEX REPLACE "    # params:\n    #   state_dir: ([^ \n]+)[^\n]*" "    params:\n      state_dir: \\1"
       _earmag_service_config "${_earmag_gateway}")
if(_earmag_service_config STREQUAL _earmag_gateway)
  message(FATAL_ERROR "EarmagPackage.cmake: deploy/gateway.yaml no longer has the commented state_dir lines "
                      "the packaged config enables")
endif()
set(_earmag_service_header "# Installed by the earmag package: deploy/gateway.yaml with state_dir under the\n"
    "# unit's StateDirectory (/var/lib/earmag). Started by `systemctl enable --now earmag`.\n")
string(CONCAT _earmag_service_config ${_earmag_service_header} "${_earmag_service_config}")
file(WRITE "${CMAKE_BINARY_DIR}/package/etc/gateway.yaml" "${_earmag_service_config}")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             "${PROJECT_SOURCE_DIR}/deploy/gateway.yaml" "${PROJECT_SOURCE_DIR}/deploy/systemd/earmag.service")

# The unit as shipped in deploy/systemd, pointed at the package's binary.
set(EARMAG_PACKAGE_PREFIX /usr)
file(READ "${PROJECT_SOURCE_DIR}/deploy/systemd/earmag.service" _earmag_unit)
string(REPLACE "/opt/earmag/bin/earmag" "${EARMAG_PACKAGE_PREFIX}/bin/earmag" _earmag_unit "${_earmag_unit}")
string(REPLACE "/opt/earmag/share/earmag" "${EARMAG_PACKAGE_PREFIX}/share/earmag" _earmag_unit "${_earmag_unit}")
file(WRITE "${CMAKE_BINARY_DIR}/package/systemd/earmag.service" "${_earmag_unit}")

install(FILES "${CMAKE_BINARY_DIR}/package/etc/gateway.yaml" DESTINATION /etc/earmag
        COMPONENT service EXCLUDE_FROM_ALL)
install(FILES "${CMAKE_BINARY_DIR}/package/systemd/earmag.service" DESTINATION /lib/systemd/system
        COMPONENT service EXCLUDE_FROM_ALL)
install(FILES "${PROJECT_SOURCE_DIR}/docs/plugins.md" DESTINATION share/doc/earmag-dev COMPONENT dev)
file(WRITE "${CMAKE_BINARY_DIR}/package/conffiles" "/etc/earmag/gateway.yaml\n")

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME earmag)
set(CPACK_PACKAGE_VENDOR earmag)
set(CPACK_PACKAGE_CONTACT "earmag maintainers <earmag@localhost>")
set(CPACK_PACKAGE_VERSION "${PROJECT_VERSION}")
set(CPACK_PACKAGING_INSTALL_PREFIX "${EARMAG_PACKAGE_PREFIX}")
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_ALL runtime service dev)
set(CPACK_COMPONENT_RUNTIME_GROUP main)
set(CPACK_COMPONENT_SERVICE_GROUP main)
set(CPACK_COMPONENT_DEV_GROUP dev)
set(CPACK_COMPONENTS_GROUPING ONE_PER_GROUP)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_STRIP_FILES ON)  # the build is RelWithDebInfo; the packages ship without the debug info
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)

set(CPACK_DEBIAN_MAIN_PACKAGE_NAME earmag)
set(CPACK_DEBIAN_MAIN_PACKAGE_SHLIBDEPS ON)
string(CONCAT CPACK_DEBIAN_MAIN_DESCRIPTION
    "automatic earbud magnetometer calibration over DDS\n"
    "The earmag host and CLI, the calibration pipeline's plugins, the DDS profiles,\n"
    "a gateway config in /etc/earmag and the systemd unit earmag.service.")
set(CPACK_DEBIAN_MAIN_PACKAGE_CONTROL_EXTRA "${CMAKE_BINARY_DIR}/package/conffiles")

set(CPACK_DEBIAN_DEV_PACKAGE_NAME earmag-dev)
# What find_package(earmag) finds in turn (cmake/earmagConfig.cmake.in), and the
# host its plugins load into.
set(CPACK_DEBIAN_DEV_PACKAGE_DEPENDS
    "earmag (= ${PROJECT_VERSION}), libfastcdr-dev, libfastrtps-dev, libeigen3-dev, cmake (>= 3.25)")
string(CONCAT CPACK_DEBIAN_DEV_DESCRIPTION
    "earmag partner SDK: build stage plugins out of tree\n"
    "find_package(earmag 2) and earmag_add_plugin(): the plugin ABI, the message\n"
    "types, the domain library and the stage test harness (docs/plugins.md).")

include(CPack)
