find_package(GTest REQUIRED)
include(GoogleTest)

# sinsid_add_test(name SOURCES ... LIBS ... LABELS ...)
# Tests find the shared data sets through SINSID_SHARED_DATASETS (default
# ../shared/datasets next to the checkout); tests skip when it is absent.
set(SINSID_SHARED_DATASETS "${PROJECT_SOURCE_DIR}/../shared/datasets" CACHE PATH "public data sets")
function(sinsid_add_test name)
  cmake_parse_arguments(A "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  if("validation" IN_LIST A_LABELS AND NOT SINSID_BUILD_VALIDATION)
    return()  # e.g. the asan preset: CI runs these numerical experiments in Release only
  endif()
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE ${A_LIBS} GTest::gtest GTest::gtest_main sinsid_flags)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests ${PROJECT_SOURCE_DIR}/src)
  sinsid_use_pch(${name} test)
  # Release: the test code itself at -O1 (build time); the libraries under
  # test keep -O3.
  if(CMAKE_BUILD_TYPE STREQUAL "Release")
    target_compile_options(${name} PRIVATE -O1)
  endif()
  target_compile_definitions(${name} PRIVATE
    SINSID_SHARED_DATASETS="${SINSID_SHARED_DATASETS}"
    SINSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    SINSID_BINARY_DIR="${PROJECT_BINARY_DIR}")
  if(NOT A_LABELS)
    set(A_LABELS unit)
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS "${A_LABELS}" DISCOVERY_TIMEOUT 60)
endfunction()

# One folder per pipeline stage, each with its own CMakeLists.txt.
file(GLOB stage_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(d ${stage_dirs})
  if(IS_DIRECTORY ${d} AND EXISTS ${d}/CMakeLists.txt)
    add_subdirectory(${d})
  endif()
endforeach()
