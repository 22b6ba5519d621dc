# io tests. The lead's binary-format and validation tests:
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/test_drive_file.cpp)
  sinsid_add_test(test_io_core SOURCES test_drive_file.cpp test_validate.cpp LIBS sinsid_io)
endif()
# Text importers, KF-GINS exporter, time tags, .npy, CSV mappings (synthetic data).
sinsid_add_test(test_io_import SOURCES test_text_parse.cpp test_import_formats.cpp LIBS sinsid_io)
# Malformed-file corpus (tests/data/malformed/) and the CLI's exit codes.
sinsid_add_test(test_io_malformed SOURCES test_malformed.cpp LIBS sinsid_io)
if(TARGET sinsid)
  add_dependencies(test_io_malformed sinsid)
endif()
# Real shared data sets (skip when absent).
sinsid_add_test(test_io_datasets SOURCES test_import_datasets.cpp LIBS sinsid_io LABELS data)
# The CSV mapping schema against the shipped mappings (python3-jsonschema).
find_package(Python3 COMPONENTS Interpreter)
if(Python3_FOUND)
  add_test(NAME io_csv_mapping_schema
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_mapping_schema.py ${PROJECT_SOURCE_DIR})
  set_tests_properties(io_csv_mapping_schema PROPERTIES LABELS unit)
endif()
