# Stage plugins, one folder each.
add_subdirectory(heading)
