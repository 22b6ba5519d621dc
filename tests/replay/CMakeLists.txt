sinsid_add_test(test_replay SOURCES test_replay.cpp LIBS sinsid_replay sinsid_sim LABELS unit)
sinsid_add_test(test_replay_validation SOURCES test_replay_validation.cpp LIBS sinsid_replay sinsid_sim LABELS validation)
