# Message types: generated from the IDL files by fastddsgen at build time.
#
# Two generations, so plugins never link Fast DDS:
#  - earmag_msgs      plain C++ classes and their CDR code (needs only Fast CDR);
#                     plugins link it (hidden inside each plugin's .so).
#  - earmag_msgs_dds  the same classes generated with -typeobject, plus the DDS
#                     type supports; the host, the CLI and tests link it. With
#                     -typeobject the class constructors register type objects
#                     with Fast DDS, which is why plugins cannot use this one.
# A target links one or the other, never both.
find_program(FASTDDSGEN fastddsgen REQUIRED)

set(EARMAG_IDL_FILES common sensors phone calibration heading truth diagnostics)
# Files without a struct produce no PubSubTypes.
set(EARMAG_IDL_WITHOUT_TOPICS common)

set(idl_paths "")
foreach(name IN LISTS EARMAG_IDL_FILES)
  list(APPEND idl_paths "${CMAKE_CURRENT_SOURCE_DIR}/${name}.idl")
endforeach()

# earmag_generate(<out_dir> <sources_var> <with_typeobject>)
function(earmag_generate out_dir sources_var with_typeobject)
  set(sources "")
  set(flags -replace)
  foreach(name IN LISTS EARMAG_IDL_FILES)
    list(APPEND sources "${out_dir}/${name}.cxx")
    if(with_typeobject)
      list(APPEND sources "${out_dir}/${name}TypeObject.cxx")
      if(NOT name IN_LIST EARMAG_IDL_WITHOUT_TOPICS)
        list(APPEND sources "${out_dir}/${name}PubSubTypes.cxx")
      endif()
    endif()
  endforeach()
  if(with_typeobject)
    list(APPEND flags -typeobject)
  endif()
  add_custom_command(
    OUTPUT ${sources}
    COMMAND ${CMAKE_COMMAND} -E make_directory "${out_dir}"
    COMMAND ${FASTDDSGEN} ${flags} -d "${out_dir}" -I "${CMAKE_CURRENT_SOURCE_DIR}" ${idl_paths}
    DEPENDS ${idl_paths}
    WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}"
    COMMENT "fastddsgen ${flags}: earmag message types"
    VERBATIM)
  set(${sources_var} ${sources} PARENT_SCOPE)
endfunction()

set(plain_dir "${CMAKE_CURRENT_BINARY_DIR}/gen_plain")
set(dds_dir "${CMAKE_CURRENT_BINARY_DIR}/gen_dds")
earmag_generate("${plain_dir}" plain_sources FALSE)
earmag_generate("${dds_dir}" dds_sources TRUE)

add_library(earmag_msgs STATIC ${plain_sources})
target_include_directories(earmag_msgs SYSTEM PUBLIC "${plain_dir}"
  $<TARGET_PROPERTY:fastrtps,INTERFACE_INCLUDE_DIRECTORIES>)  # header-only fixed_string
target_link_libraries(earmag_msgs PUBLIC fastcdr)
set_target_properties(earmag_msgs PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)

add_library(earmag_msgs_dds STATIC ${dds_sources})
target_include_directories(earmag_msgs_dds SYSTEM PUBLIC "${dds_dir}")
target_link_libraries(earmag_msgs_dds PUBLIC fastcdr fastrtps)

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
