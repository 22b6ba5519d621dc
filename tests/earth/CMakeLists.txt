sinsid_add_test(test_earth SOURCES test_earth.cpp LIBS sinsid_earth LABELS unit)
