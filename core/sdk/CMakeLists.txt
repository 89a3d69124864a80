# The plugin SDK: the C ABI header, the C++ wrapper and the message types.
add_library(earmag_sdk_headers INTERFACE)
target_include_directories(earmag_sdk_headers INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
# Message classes come from earmag_msgs (plugins) or earmag_msgs_dds (host): see idl/.

# Compiled into every plugin (static, position independent).
add_library(earmag_plugin_sdk STATIC src/plugin_sdk.cpp)
target_link_libraries(earmag_plugin_sdk PUBLIC earmag_sdk_headers earmag_msgs PRIVATE earmag_warnings)
set_target_properties(earmag_plugin_sdk PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)

install(DIRECTORY include/earmag DESTINATION include)
