sinsid_add_test(test_align SOURCES test_align.cpp LIBS sinsid_align)
