sinsid_add_test(test_replay SOURCES test_replay.cpp LIBS sinsid_replay sinsid_sim LABELS unit)
sinsid_add_test(test_alignment SOURCES test_alignment.cpp LIBS sinsid_replay sinsid_sim LABELS unit)
sinsid_add_test(test_preset SOURCES test_preset.cpp LIBS sinsid_replay LABELS unit)
sinsid_add_test(test_replay_validation SOURCES test_replay_validation.cpp LIBS sinsid_replay sinsid_sim LABELS validation)
find_program(SINSID_PYTHON3_REPLAY python3)
if(SINSID_PYTHON3_REPLAY)
  add_test(NAME replay_cli_schema COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/replay_cli_schema.sh
           $<TARGET_FILE:sinsid> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_scratch/replay_cli)
  set_tests_properties(replay_cli_schema PROPERTIES LABELS unit)
endif()
if(SINSID_PYTHON3_REPLAY)
  add_test(NAME replay_config_schema COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/replay_config_schema.sh
           $<TARGET_FILE:sinsid> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_scratch/replay_config_schema)
  set_tests_properties(replay_config_schema PROPERTIES LABELS unit)
endif()
# ZLIB: src/replay/reference.cpp reads gzip truth files (see the note in the report on the replay component DEPS).
sinsid_add_test(test_reference SOURCES test_reference.cpp LIBS sinsid_replay sinsid_io sinsid_earth ZLIB::ZLIB LABELS data)
if(SINSID_PYTHON3_REPLAY)
  add_test(NAME replay_real_walk COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/replay_real_walk.sh
           $<TARGET_FILE:sinsid> ${PROJECT_SOURCE_DIR} ${SINSID_SHARED_DATASETS} ${PROJECT_BINARY_DIR}/test_scratch/replay_real_walk)
  set_tests_properties(replay_real_walk PROPERTIES LABELS data SKIP_RETURN_CODE 77)
endif()
if(SINSID_PYTHON3_REPLAY)
  add_test(NAME replay_comma2k19 COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/replay_comma2k19.sh
           $<TARGET_FILE:sinsid> ${PROJECT_SOURCE_DIR} ${SINSID_SHARED_DATASETS} ${PROJECT_BINARY_DIR}/test_scratch/replay_comma2k19)
  set_tests_properties(replay_comma2k19 PROPERTIES LABELS data SKIP_RETURN_CODE 77)
endif()
