sinsid_add_test(test_core SOURCES test_conventions.cpp test_status.cpp LIBS sinsid_core)
