# Run after fastddsgen (idl/CMakeLists.txt): bounds the sequences of strings in
# the generated deserializers before they are allocated.
#
# Why: for a sequence of strings fastddsgen 2.x writes
#     dcdr >> sequence_size; m_x.resize(sequence_size);
# with sequence_size straight from the wire (Fast CDR's own vector reader
# checks the length against the bytes left; this path does not). One
# 200-byte IngressDiagnostics claiming 2^32 ids made the decoder allocate
# hundreds of GB (found by tests/fuzz/fuzz_cdr; regression input in
# tests/fuzz/regressions/fuzz_cdr/). Every string takes at least 5 bytes of the
# message, and cdr_decode refuses messages above getMaxCdrSerializedSize(), so
# a longer sequence is malformed: Fast CDR's NotEnoughMemoryException, which
# cdr_decode turns into a counted rejection like any other malformed sample.
# Usage: cmake -DFILES=a.cxx;b.cxx -P BoundGeneratedSequences.cmake
foreach(f IN LISTS FILES)
  file(READ "${f}" text)
  string(REGEX REPLACE
    "([ ]+)(m_[A-Za-z0-9_]+)\\.resize\\(sequence_size\\);"
    "\\1if (sequence_size > getMaxCdrSerializedSize() / 5)  // earmag: cmake/BoundGeneratedSequences.cmake\n\\1{\n\\1    throw eprosima::fastcdr::exception::NotEnoughMemoryException(\"sequence longer than the message can hold\");\n\\1}\n\\1\\2.resize(sequence_size);"
    bounded "${text}")
  if(NOT bounded STREQUAL text)
    if(NOT bounded MATCHES "NotEnoughMemoryException.h")
      string(REPLACE "#include <fastcdr/Cdr.h>" "#include <fastcdr/Cdr.h>\n#include <fastcdr/exceptions/NotEnoughMemoryException.h>"
             bounded "${bounded}")
    endif()
    file(WRITE "${f}" "${bounded}")
  endif()
endforeach()
