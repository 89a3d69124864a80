# Warnings for the project's own code (generated IDL code is compiled without them).
add_library(earmag_warnings INTERFACE)
target_compile_options(earmag_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
  -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Wunused -Woverloaded-virtual
  -Wnull-dereference -Wformat=2 -Wimplicit-fallthrough)
if(EARMAG_WERROR)
  target_compile_options(earmag_warnings INTERFACE -Werror)
endif()
