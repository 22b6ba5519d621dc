sinsid_add_test(test_ident_parameters SOURCES test_parameters.cpp LIBS sinsid_ident LABELS unit)
sinsid_add_test(test_identify SOURCES test_identify.cpp LIBS sinsid_solvers sinsid_sim LABELS unit)
sinsid_add_test(test_identify_job SOURCES test_identify_job.cpp LIBS sinsid_solvers sinsid_sim LABELS unit)
find_program(SINSID_PYTHON3_IDENT python3)
if(SINSID_PYTHON3_IDENT)
  add_test(NAME identify_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/identify_cli.sh
           $<TARGET_FILE:sinsid> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_scratch/identify_cli)
  set_tests_properties(identify_cli PROPERTIES LABELS unit)
endif()
sinsid_add_test(test_identify_validation SOURCES test_identify_validation.cpp LIBS sinsid_solvers sinsid_sim LABELS validation)
sinsid_add_test(test_identify_efficiency SOURCES test_identify_efficiency.cpp LIBS sinsid_solvers sinsid_sim LABELS validation)
sinsid_add_test(test_identify_precision SOURCES test_identify_precision.cpp LIBS sinsid_solvers sinsid_sim LABELS validation)
if(SINSID_PYTHON3_IDENT)
  # Independent data (../shared/datasets): skipped when absent; Release only
  # (label validation), about 2 min on 2 cores.
  add_test(NAME identify_flights COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/identify_flights.sh
           $<TARGET_FILE:sinsid> ${SINSID_SHARED_DATASETS} ${PROJECT_BINARY_DIR}/test_scratch/identify_flights)
  set_tests_properties(identify_flights PROPERTIES LABELS "data;validation" SKIP_RETURN_CODE 77 TIMEOUT 900)
endif()
add_test(NAME identify_mems COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/identify_mems.sh
         $<TARGET_FILE:sinsid> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_scratch/identify_mems)
set_tests_properties(identify_mems PROPERTIES LABELS validation TIMEOUT 600)
