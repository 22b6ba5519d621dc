sinsid_add_test(test_replay SOURCES test_replay.cpp LIBS sinsid_replay sinsid_sim LABELS unit)
sinsid_add_test(test_replay_validation SOURCES test_replay_validation.cpp LIBS sinsid_replay sinsid_sim LABELS validation)
find_program(SINSID_PYTHON3_REPLAY python3)
if(SINSID_PYTHON3_REPLAY)
  add_test(NAME replay_cli_schema COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/replay_cli_schema.sh
           $<TARGET_FILE:sinsid> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_scratch/replay_cli)
  set_tests_properties(replay_cli_schema PROPERTIES LABELS unit)
endif()
