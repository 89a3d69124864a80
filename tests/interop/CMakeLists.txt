# Interoperability with the tools people open earmag recordings in.
#
# recording_npm_interop_test: Foxglove's own npm packages (@mcap/core,
# @foxglove/omgidl-parser, @foxglove/omgidl-serialization) decode a recording
# written by RecordingWriter, field for field, through decode_recording.mjs.
# Needs node and npm (skipped without them); installs the packages pinned in
# decode_recording.mjs into <build>/npm-omgidl on first run. Labelled npm as
# well, like mcap_npm_interop_test, so `ctest -LE npm` leaves out every test that
# needs the registry; the timeout leaves room for that first install.
earmag_add_gtest(NAME recording_npm_interop_test
  SOURCES recording_npm_interop_test.cpp
  LIBS earmag_recording earmag_sim earmag_msgs_catalog earmag_test_support earmag_util
  LABELS "interop;npm"
  TIMEOUT 600)
