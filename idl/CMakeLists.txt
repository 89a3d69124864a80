# Message types: generated from the IDL files by fastddsgen at build time.
#
#  - earmag_msgs      the C++ classes and their CDR code (needs only Fast CDR);
#                     plugins link it (hidden inside each plugin's .so).
#  - earmag_msgs_dds  the DDS type supports (needs Fast DDS); only the host,
#                     the CLI and tests link it.
#
# Generated without -typeobject, deliberately (docs/architecture.md, "Type
# objects"): with type objects announced in discovery, Fast DDS 2.9 builds
# dynamic types from remote announcements and crashes (SIGSEGV) on the keyed,
# aliased-string members every earmag type has. Matching uses type names; the
# IDL text travels with recordings instead.
find_program(FASTDDSGEN fastddsgen REQUIRED)

set(EARMAG_IDL_FILES common sensors phone calibration heading truth diagnostics)
# Files without a struct produce no PubSubTypes.
set(EARMAG_IDL_WITHOUT_TOPICS common)

# Generated under an earmag/msg/ prefix, as installed: code includes <earmag/msg/calibration.h>.
set(gen_root "${CMAKE_CURRENT_BINARY_DIR}/gen")
set(gen_dir "${gen_root}/earmag/msg")
set(idl_paths "")
set(type_sources "")
set(type_headers "")
set(dds_sources "")
foreach(name IN LISTS EARMAG_IDL_FILES)
  list(APPEND idl_paths "${CMAKE_CURRENT_SOURCE_DIR}/${name}.idl")
  list(APPEND type_sources "${gen_dir}/${name}.cxx")
  list(APPEND type_headers "${gen_dir}/${name}.h")
  if(NOT name IN_LIST EARMAG_IDL_WITHOUT_TOPICS)
    list(APPEND dds_sources "${gen_dir}/${name}PubSubTypes.cxx")
  endif()
endforeach()

add_custom_command(
  OUTPUT ${type_sources} ${dds_sources}
  COMMAND ${CMAKE_COMMAND} -E make_directory "${gen_dir}"
  COMMAND ${FASTDDSGEN} -replace -d "${gen_dir}" -I "${CMAKE_CURRENT_SOURCE_DIR}" ${idl_paths}
  COMMAND ${CMAKE_COMMAND} "-DFILES=${type_sources}" -P "${PROJECT_SOURCE_DIR}/cmake/BoundGeneratedSequences.cmake"
  DEPENDS ${idl_paths} "${PROJECT_SOURCE_DIR}/cmake/BoundGeneratedSequences.cmake"
  WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}"
  COMMENT "fastddsgen: earmag message types"
  VERBATIM)

add_library(earmag_msgs STATIC ${type_sources})
target_include_directories(earmag_msgs SYSTEM PUBLIC $<BUILD_INTERFACE:${gen_root}> $<INSTALL_INTERFACE:include>
  $<TARGET_PROPERTY:fastrtps,INTERFACE_INCLUDE_DIRECTORIES>)  # header-only fixed_string
target_link_libraries(earmag_msgs PUBLIC fastcdr)
set_target_properties(earmag_msgs PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
  EXPORT_NAME msgs)
# Part of the installed SDK (core/sdk/CMakeLists.txt exports it).
install(FILES ${type_headers} DESTINATION include/earmag/msg COMPONENT dev)

add_library(earmag_msgs_dds STATIC ${dds_sources})
target_link_libraries(earmag_msgs_dds PUBLIC earmag_msgs fastrtps)

# The IDL text of every file, compiled in: recordings store it as their schemas.
set(idl_text_cpp "${CMAKE_CURRENT_BINARY_DIR}/idl_text.cpp")
add_custom_command(
  OUTPUT "${idl_text_cpp}"
  COMMAND ${CMAKE_COMMAND} -DOUT=${idl_text_cpp} -DIDL_DIR=${CMAKE_CURRENT_SOURCE_DIR}
          "-DNAMES=${EARMAG_IDL_FILES}" -P "${PROJECT_SOURCE_DIR}/cmake/EmbedIdl.cmake"
  DEPENDS ${idl_paths} "${PROJECT_SOURCE_DIR}/cmake/EmbedIdl.cmake"
  COMMENT "Embedding IDL text"
  VERBATIM)
add_library(earmag_idl_text STATIC "${idl_text_cpp}")
target_include_directories(earmag_idl_text PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/include")
