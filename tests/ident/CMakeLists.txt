sinsid_add_test(test_ident_parameters SOURCES test_parameters.cpp LIBS sinsid_ident LABELS unit)
sinsid_add_test(test_identify SOURCES test_identify.cpp LIBS sinsid_solvers sinsid_sim LABELS unit)
find_program(SINSID_PYTHON3_IDENT python3)
if(SINSID_PYTHON3_IDENT)
  add_test(NAME identify_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/identify_cli.sh
           $<TARGET_FILE:sinsid> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_scratch/identify_cli)
  set_tests_properties(identify_cli PROPERTIES LABELS unit)
endif()
sinsid_add_test(test_identify_validation SOURCES test_identify_validation.cpp LIBS sinsid_solvers sinsid_sim LABELS validation)
