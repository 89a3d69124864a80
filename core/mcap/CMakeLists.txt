# earmag_mcap: MCAP recording writer and validating reader, written from the MCAP
# specification (docs/mcap.md). No third-party code; CRC-32 is implemented here.
add_library(earmag_mcap STATIC
  crc32.cpp
  mcap_reader.cpp
  recording_bytes.cpp
  mcap_writer.cpp)
target_include_directories(earmag_mcap PUBLIC ${PROJECT_SOURCE_DIR}/core)
target_compile_features(earmag_mcap PUBLIC cxx_std_17)
target_link_libraries(earmag_mcap PRIVATE earmag_regular_file earmag_warnings)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME mcap_roundtrip_test
    SOURCES tests/mcap_roundtrip_test.cpp
    LIBS earmag_mcap earmag_test_support)
  earmag_add_gtest(NAME mcap_streaming_test
    SOURCES tests/mcap_streaming_test.cpp
    LIBS earmag_mcap earmag_test_support)
  earmag_add_gtest(NAME mcap_damage_test
    SOURCES tests/mcap_damage_test.cpp
    LIBS earmag_mcap earmag_test_support)
  # Runs the reference @mcap/core readers (installed from npm into the build tree on
  # first use) over an earmag recording; skipped when node/npm are not on PATH.
  earmag_add_gtest(NAME mcap_npm_interop_test
    SOURCES tests/mcap_npm_interop_test.cpp
    LIBS earmag_mcap nlohmann_json::nlohmann_json earmag_test_support earmag_util
    LABELS npm
    TIMEOUT 600)
endif()
