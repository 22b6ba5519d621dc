# End-to-end tests of `sinsid serve` (docs/service.md): python3 unittest
# files, each `python3 test_X.py SINSID SRC_DIR WORK_DIR`. Registered only
# with the service library and a python3 that has requests and jsonschema
# (referencing when jsonschema >= 4.18, else RefResolver: Debian 12's 4.10). tests/CMakeLists.txt adds this folder by its glob.
if(NOT TARGET sinsid_service)
  return()
endif()
find_program(SINSID_PYTHON3_SERVICE python3)
if(NOT SINSID_PYTHON3_SERVICE)
  return()
endif()
execute_process(COMMAND ${SINSID_PYTHON3_SERVICE} -c "import requests, jsonschema"
                RESULT_VARIABLE sinsid_service_py_rc OUTPUT_QUIET ERROR_QUIET)
if(NOT sinsid_service_py_rc EQUAL 0)
  message(STATUS "tests/service: python3 lacks requests/jsonschema; service tests not registered")
  return()
endif()
foreach(t postflight auth_matrix bad_input durability concurrency openapi report_pdf tls)
  add_test(NAME service_${t}
           COMMAND ${SINSID_PYTHON3_SERVICE} ${CMAKE_CURRENT_SOURCE_DIR}/test_${t}.py
                   $<TARGET_FILE:sinsid> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_scratch/service_${t})
  # One at a time: they start servers and workers and time themselves on a
  # small machine.
  set_tests_properties(service_${t} PROPERTIES LABELS service TIMEOUT 300 RESOURCE_LOCK sinsid_service)
endforeach()
# `sinsid serve --launcher 'mpirun ...'` (label mpi too: CI's ASan pass
# excludes both): needs the MPI layer and mpirun; run as root in CI, so the
# environment of tests/mpi.
if(SINSID_MPI AND MPIEXEC_EXECUTABLE)
  add_test(NAME service_launcher
           COMMAND ${SINSID_PYTHON3_SERVICE} ${CMAKE_CURRENT_SOURCE_DIR}/test_launcher.py
                   $<TARGET_FILE:sinsid> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_scratch/service_launcher)
  set_tests_properties(service_launcher PROPERTIES LABELS "service;mpi" TIMEOUT 400 RESOURCE_LOCK sinsid_service
                       ENVIRONMENT "SINSID_TEST_MPIRUN=${MPIEXEC_EXECUTABLE};OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_btl=self,vader;OMPI_MCA_rmaps_base_oversubscribe=1;OMPI_MCA_hwloc_base_binding_policy=none")
endif()
