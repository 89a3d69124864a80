# Stage plugins, one folder each.
add_subdirectory(heading)
add_subdirectory(unlock_events)
add_subdirectory(glance_events)
add_subdirectory(reference_checks)
