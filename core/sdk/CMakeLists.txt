# The plugin SDK: the C ABI header, the C++ wrapper, the message types and the
# stage test harness. Installed as the CMake package `earmag` (target
# earmag::sdk, function earmag_add_plugin): docs/plugins.md, "Building out of tree".
add_library(earmag_sdk_headers INTERFACE)
target_include_directories(earmag_sdk_headers INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_compile_features(earmag_sdk_headers INTERFACE cxx_std_17)
set_target_properties(earmag_sdk_headers PROPERTIES EXPORT_NAME sdk_headers)
# Message classes come from earmag_msgs (plugins) or earmag_msgs_dds (host): see idl/.

# Compiled into every plugin (static, position independent).
add_library(earmag_plugin_sdk STATIC src/plugin_sdk.cpp)
target_link_libraries(earmag_plugin_sdk PUBLIC earmag_sdk_headers earmag_msgs PRIVATE
  $<BUILD_INTERFACE:earmag_warnings>)
set_target_properties(earmag_plugin_sdk PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON EXPORT_NAME plugin_sdk)

# What a plugin links, in tree and out: earmag::sdk.
add_library(earmag_sdk INTERFACE)
target_link_libraries(earmag_sdk INTERFACE earmag_plugin_sdk)
set_target_properties(earmag_sdk PROPERTIES EXPORT_NAME sdk)
add_library(earmag::sdk ALIAS earmag_sdk)

install(DIRECTORY include/earmag DESTINATION include COMPONENT dev)
