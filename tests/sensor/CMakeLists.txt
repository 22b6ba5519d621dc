sinsid_add_test(test_sensor
  SOURCES test_statistics.cpp test_primary_config.cpp test_primary_filter.cpp test_primary_stuck.cpp test_decimation.cpp
          test_compensation.cpp
  LIBS sinsid_sensor)
# Separate executable: it replaces the global operator new to count allocations.
sinsid_add_test(test_sensor_alloc SOURCES test_primary_alloc.cpp LIBS sinsid_sensor)
