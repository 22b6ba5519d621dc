sinsid_add_test(test_mechanization SOURCES test_mechanization.cpp LIBS sinsid_ins LABELS unit)
