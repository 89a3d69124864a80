# Stage plugins, one folder each.
add_subdirectory(heading)
add_subdirectory(unlock_events)
add_subdirectory(glance_events)
add_subdirectory(reference_checks)
add_subdirectory(drift_monitor)
add_subdirectory(lr_fusion)

add_subdirectory(offset_fit)
add_subdirectory(paper_fit)
add_subdirectory(sphere_fit)
add_subdirectory(fixed_heading_fit)
add_subdirectory(null_sink)
add_subdirectory(interference_fit)

# Everything a shipped config can name, for tests that run whole configs.
add_custom_target(earmag_all_plugins DEPENDS earmag_heading earmag_unlock_events earmag_glance_events
  earmag_reference_checks earmag_drift_monitor earmag_lr_fusion earmag_offset_fit earmag_paper_fit
  earmag_sphere_fit earmag_fixed_heading_fit earmag_null_sink earmag_interference_fit)
