# Lockstep replay: sample-time timers, inline strands, the replay driver.
earmag_add_gtest(NAME sample_time_timers_test SOURCES sample_time_timers_test.cpp
  LIBS earmag_host earmag_test_support LABELS unit)
earmag_add_gtest(NAME lockstep_replay_test SOURCES lockstep_replay_test.cpp
  LIBS earmag_replay earmag_sim earmag_recording earmag_test_support LABELS integration)
add_dependencies(lockstep_replay_test earmag_all_plugins)
# Issue 4's acceptance on the adversarial preset, through deploy/gateway.yaml.
earmag_add_gtest(NAME adversarial_acceptance_test SOURCES adversarial_acceptance_test.cpp
  LIBS earmag_replay earmag_eval earmag_sim earmag_recording earmag_test_support LABELS integration)
add_dependencies(adversarial_acceptance_test earmag_all_plugins)
# Issue 5's acceptance on the shared BROAD trials (skipped without them).
earmag_add_gtest(NAME broad_acceptance_test SOURCES broad_acceptance_test.cpp
  LIBS earmag_broad earmag_replay earmag_eval earmag_test_support LABELS integration)
add_dependencies(broad_acceptance_test earmag_all_plugins)
# Issue 10's acceptance: headings while the earbuds play, through deploy/gateway.yaml.
earmag_add_gtest(NAME interference_acceptance_test SOURCES interference_acceptance_test.cpp
  LIBS earmag_replay earmag_eval earmag_sim earmag_recording earmag_test_support LABELS integration)
add_dependencies(interference_acceptance_test earmag_all_plugins)
