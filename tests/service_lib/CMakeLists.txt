# The service library without HTTP (src/service): migrations, tokens, units,
# the job queue's order and retries, calibration versions, the QA verdict,
# atomic artifacts. The HTTP end-to-end suite is tests/service/.
sinsid_add_test(test_service_lib SOURCES test_service_lib.cpp LIBS sinsid_service sinsid_sim LABELS unit)
