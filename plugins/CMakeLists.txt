# Stage plugins, one folder each.
add_subdirectory(heading)
add_subdirectory(unlock_events)
add_subdirectory(glance_events)
add_subdirectory(reference_checks)
add_subdirectory(drift_monitor)
add_subdirectory(lr_fusion)
