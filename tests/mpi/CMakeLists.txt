# Fleet batches (no MPI needed) and MPI runs (label mpi: CI's ASan pass
# excludes it, OpenMPI's own allocations show up as leaks there).
find_program(SINSID_PYTHON3_MPI python3)
if(NOT SINSID_PYTHON3_MPI)
  return()
endif()
add_test(NAME fleet_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fleet_cli.sh
         $<TARGET_FILE:sinsid> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_scratch/fleet_cli)
set_tests_properties(fleet_cli PROPERTIES LABELS unit TIMEOUT 120)
if(NOT SINSID_MPI)
  return()  # built without MPI: nothing below can run
endif()
# Local and fast, also as root (CI): shared memory only, no binding.
set(sinsid_mpi_env OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl=self,vader
    OMPI_MCA_rmaps_base_oversubscribe=1 OMPI_MCA_hwloc_base_binding_policy=none)
foreach(t mpi_identify_bitwise mpi_rank_failure mpi_fleet)
  add_test(NAME ${t} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/${t}.sh
           $<TARGET_FILE:sinsid> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_scratch/${t} ${MPIEXEC_EXECUTABLE})
  set_tests_properties(${t} PROPERTIES LABELS mpi TIMEOUT 180 ENVIRONMENT "${sinsid_mpi_env}" RUN_SERIAL TRUE)
endforeach()
