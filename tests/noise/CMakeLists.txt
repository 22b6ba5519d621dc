# Noise analysis and static calibration (issue 5).
foreach(t allan noise_fit static_record multipos noise_data)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/test_${t}.cpp)
    set(lbl unit)
    if(t STREQUAL "noise_data")
      set(lbl data)
    endif()
    sinsid_add_test(test_noise_${t} SOURCES test_${t}.cpp LIBS sinsid_noise ZLIB::ZLIB LABELS ${lbl})
  endif()
endforeach()
sinsid_add_test(test_noise_jobs SOURCES test_noise_jobs.cpp LIBS sinsid_noise ZLIB::ZLIB LABELS unit)
find_program(SINSID_PYTHON3_NOISE python3)
if(SINSID_PYTHON3_NOISE)
  # CLI: plausibility checks of calibrate-static on raw counts (shared xsens data; skipped when absent).
  add_test(NAME calibrate_static_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/calibrate_static_cli.sh
           $<TARGET_FILE:sinsid> ${SINSID_SHARED_DATASETS} ${PROJECT_BINARY_DIR}/test_scratch/calibrate_static_cli)
  set_tests_properties(calibrate_static_cli PROPERTIES LABELS data SKIP_RETURN_CODE 77)
endif()
if(SINSID_PYTHON3_NOISE)
  # CLI: allan.json / noise-priors.json against their schemas, ACF sigmas (SMAC data; skipped when absent).
  add_test(NAME allan_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/allan_cli.sh
           $<TARGET_FILE:sinsid> ${PROJECT_SOURCE_DIR} ${SINSID_SHARED_DATASETS} ${PROJECT_BINARY_DIR}/test_scratch/allan_cli)
  set_tests_properties(allan_cli PROPERTIES LABELS data SKIP_RETURN_CODE 77)
endif()
