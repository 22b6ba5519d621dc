cmake_minimum_required(VERSION 3.25)
project(sinsid VERSION 0.1.0 LANGUAGES CXX)

# sinsid: identification of SINS error parameters from recorded drives.
# Layout: one component library per pipeline stage (src/<stage>), all of them
# together form the core library sinsid::core; tools/ holds the thin CLI.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SINSID_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(SINSID_BUILD_BENCH "Build Google Benchmark targets" ON)
option(SINSID_BUILD_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(SINSID_BUILD_VALIDATION "Build the tests labelled validation (Monte-Carlo experiments, Release only in CI)" ON)
include(CTest)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 2.1 REQUIRED)
find_package(Ceres 2.1 REQUIRED)
find_package(NLopt 2.7 REQUIRED PATHS /usr/lib/x86_64-linux-gnu/cmake/nlopt_cxx NO_DEFAULT_PATH)
find_package(OpenSSL REQUIRED)          # SHA-256 of source files (provenance)
find_path(XXHASH_INCLUDE_DIR xxhash.h REQUIRED)  # block checksums of the binary drive format
find_library(XXHASH_LIBRARY xxhash REQUIRED)
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)               # gzip CSV static records (noise analysis)

# Warnings as errors on our own targets only; never -ffast-math (bitwise determinism).
add_library(sinsid_flags INTERFACE)
target_compile_options(sinsid_flags INTERFACE -Wall -Wextra -Werror -Wno-unused-parameter
  # GCC 12 false positives in libstdc++ string code (GCC bug 105329).
  $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)
target_compile_definitions(sinsid_flags INTERFACE EIGEN_DONT_PARALLELIZE)
if(SINSID_SANITIZE)
  # UBSan's alignment and null checks instrument every Eigen coefficient
  # access and doubled the compile time of the filter (eskf_15.cpp: 42 s ->
  # 30 s without them); ASan still reports any invalid access there. They stay
  # on where they find real bugs: the parsers of untrusted bytes (io, core and
  # the fuzz-corpus harnesses, property SINSID_UBSAN_POINTER_CHECKS). Every
  # other UBSan check is on everywhere.
  target_compile_options(sinsid_flags INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
    "$<$<NOT:$<BOOL:$<TARGET_PROPERTY:SINSID_UBSAN_POINTER_CHECKS>>>:-fno-sanitize=alignment,null>")
  target_link_options(sinsid_flags INTERFACE -fsanitize=address,undefined)
endif()

# Precompiled headers (build time only: every translation unit otherwise
# re-parses Eigen, nlohmann-json and the standard library, ~3-5 s each, twice
# in CI). Three donors because GCC rejects a PCH built with -fPIC in a -fPIE
# translation unit: sinsid_pch_lib for the static libraries, sinsid_pch_exe
# for the CLI, benchmarks and corpus tests, sinsid_pch_test (adds GoogleTest)
# for the unit tests. Off with
# a compiler launcher such as ccache (which would not cache PCH users) and for
# the libFuzzer build.
option(SINSID_PCH "Precompiled headers for the standard, Eigen, json and gtest headers" ON)
set(SINSID_USE_PCH OFF)
if(SINSID_PCH AND NOT CMAKE_CXX_COMPILER_LAUNCHER AND NOT SINSID_BUILD_FUZZ)
  set(SINSID_USE_PCH ON)
  find_package(GTest REQUIRED)
  set(pch_std <algorithm> <array> <chrono> <cmath> <cstdint> <cstring> <filesystem> <fstream> <functional>
              <map> <memory> <optional> <sstream> <string> <string_view> <utility> <vector>
              <Eigen/Dense> <nlohmann/json.hpp>)
  file(CONFIGURE OUTPUT ${PROJECT_BINARY_DIR}/pch_anchor.cpp CONTENT "// PCH donor translation unit (CMakeLists.txt)\n")
  add_library(sinsid_pch_lib OBJECT ${PROJECT_BINARY_DIR}/pch_anchor.cpp)
  target_link_libraries(sinsid_pch_lib PRIVATE Eigen3::Eigen nlohmann_json::nlohmann_json sinsid_flags)
  target_precompile_headers(sinsid_pch_lib PRIVATE ${pch_std})
  foreach(kind exe test)
    add_library(sinsid_pch_${kind} OBJECT ${PROJECT_BINARY_DIR}/pch_anchor.cpp)
    set_target_properties(sinsid_pch_${kind} PROPERTIES POSITION_INDEPENDENT_CODE OFF)
    target_compile_options(sinsid_pch_${kind} PRIVATE -fPIE)
  endforeach()
  target_link_libraries(sinsid_pch_exe PRIVATE Eigen3::Eigen nlohmann_json::nlohmann_json sinsid_flags)
  target_precompile_headers(sinsid_pch_exe PRIVATE ${pch_std})
  # GTest's imported target also defines GTEST_HAS_PTHREAD: a PCH of its own.
  target_link_libraries(sinsid_pch_test PRIVATE Eigen3::Eigen nlohmann_json::nlohmann_json GTest::gtest sinsid_flags)
  target_precompile_headers(sinsid_pch_test PRIVATE ${pch_std} <gtest/gtest.h>)
  if(CMAKE_BUILD_TYPE STREQUAL "Release")
    target_compile_options(sinsid_pch_test PRIVATE -O1)  # as the tests (tests/CMakeLists.txt)
  endif()
  # An unusable PCH is reported (not silently slower), but is not an error.
  # Through a PCH, GCC 12 no longer treats libstdc++'s inlined string code as
  # system-header code and reports the -Wstringop-overflow/-overread and -Warray-bounds false positives of
  # GCC bug 105329 (the same family as -Wno-restrict above).
  target_compile_options(sinsid_flags INTERFACE -Winvalid-pch -Wno-error=invalid-pch
    "$<$<CXX_COMPILER_ID:GNU>:-Wno-stringop-overflow;-Wno-stringop-overread;-Wno-array-bounds>")
endif()
# sinsid_use_pch(target lib|exe|test)
function(sinsid_use_pch target kind)
  if(SINSID_USE_PCH)
    target_precompile_headers(${target} REUSE_FROM sinsid_pch_${kind})
  endif()
endfunction()

# sinsid_add_component(stage DEPS ...): static library from src/<stage>/*.cpp
set(SINSID_COMPONENTS "")
function(sinsid_add_component stage)
  cmake_parse_arguments(A "" "" "DEPS" ${ARGN})
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/${stage}/*.cpp)
  if(srcs)
    add_library(sinsid_${stage} STATIC ${srcs})
    target_include_directories(sinsid_${stage} PUBLIC ${PROJECT_SOURCE_DIR}/include PRIVATE ${PROJECT_SOURCE_DIR}/src)
    target_link_libraries(sinsid_${stage} PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json ${A_DEPS} PRIVATE sinsid_flags)
    sinsid_use_pch(sinsid_${stage} lib)
  else()  # stage not written yet: header-only placeholder target
    add_library(sinsid_${stage} INTERFACE)
    target_include_directories(sinsid_${stage} INTERFACE ${PROJECT_SOURCE_DIR}/include)
    target_link_libraries(sinsid_${stage} INTERFACE Eigen3::Eigen nlohmann_json::nlohmann_json ${A_DEPS})
  endif()
  set(SINSID_COMPONENTS ${SINSID_COMPONENTS} sinsid_${stage} PARENT_SCOPE)
endfunction()

# Stages in data-flow order; each may depend only on earlier ones.
sinsid_add_component(core DEPS OpenSSL::Crypto)
sinsid_add_component(io DEPS sinsid_core OpenSSL::Crypto ${XXHASH_LIBRARY})
target_include_directories(sinsid_io PRIVATE ${XXHASH_INCLUDE_DIR})
set_target_properties(sinsid_core sinsid_io PROPERTIES SINSID_UBSAN_POINTER_CHECKS ON)  # see SINSID_SANITIZE

sinsid_add_component(earth DEPS sinsid_core)
sinsid_add_component(sensor DEPS sinsid_io)
sinsid_add_component(ins DEPS sinsid_earth sinsid_io)
sinsid_add_component(sim DEPS sinsid_ins sinsid_sensor sinsid_earth sinsid_io)
sinsid_add_component(filter DEPS sinsid_ins sinsid_earth sinsid_io)
sinsid_add_component(align DEPS sinsid_filter sinsid_ins sinsid_earth sinsid_io)
sinsid_add_component(replay DEPS sinsid_align sinsid_filter sinsid_sensor sinsid_ins sinsid_earth sinsid_io ZLIB::ZLIB)
sinsid_add_component(noise DEPS sinsid_io sinsid_sensor Ceres::ceres ZLIB::ZLIB)
sinsid_add_component(ident DEPS sinsid_replay Threads::Threads)
sinsid_add_component(report DEPS sinsid_replay sinsid_io ZLIB::ZLIB)
if(TARGET sinsid_report)
  get_target_property(report_type sinsid_report TYPE)
  if(report_type STREQUAL "STATIC_LIBRARY")
    # The report embeds web/ (uPlot from npm, report.js/css) at generation time.
    target_compile_definitions(sinsid_report PRIVATE SINSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  endif()
endif()

# Solver adapters (solvers/<library>/*.cpp): the identification problem of
# src/ident minimized by Ceres and NLopt.
file(GLOB_RECURSE sinsid_solver_srcs CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/solvers/*.cpp)
list(FILTER sinsid_solver_srcs EXCLUDE REGEX "/solvers/mpi/")  # sinsid_mpi below: the solvers stay MPI-free
if(sinsid_solver_srcs)
  add_library(sinsid_solvers STATIC ${sinsid_solver_srcs})
  target_include_directories(sinsid_solvers PUBLIC ${PROJECT_SOURCE_DIR}/include PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(sinsid_solvers PUBLIC sinsid_ident sinsid_sim sinsid_report Ceres::ceres NLopt::nlopt_cxx PRIVATE sinsid_flags)
  sinsid_use_pch(sinsid_solvers lib)
  list(APPEND SINSID_COMPONENTS sinsid_solvers)
endif()

# The identification service (src/service/, docs/service.md): SQLite via
# SQLiteCpp, HTTP via cpp-httplib (Debian's build, with OpenSSL for TLS).
find_package(SQLiteCpp REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
# schemas/openapi.json is embedded, so `GET /v1/openapi.json` serves the
# document the tests check, byte for byte.
add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/openapi_embed.cpp
  COMMAND ${CMAKE_COMMAND} -DIN=${PROJECT_SOURCE_DIR}/schemas/openapi.json -DOUT=${PROJECT_BINARY_DIR}/openapi_embed.cpp
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_text.cmake
  DEPENDS ${PROJECT_SOURCE_DIR}/schemas/openapi.json ${PROJECT_SOURCE_DIR}/cmake/embed_text.cmake VERBATIM)
file(GLOB sinsid_service_srcs CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/service/*.cpp)
add_library(sinsid_service STATIC ${sinsid_service_srcs} ${PROJECT_BINARY_DIR}/openapi_embed.cpp)
target_include_directories(sinsid_service PUBLIC ${PROJECT_SOURCE_DIR}/include PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(sinsid_service PUBLIC sinsid_solvers sinsid_noise SQLiteCpp PkgConfig::HTTPLIB OpenSSL::Crypto Threads::Threads
                      PRIVATE sinsid_flags)
sinsid_use_pch(sinsid_service lib)
if(SINSID_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC 12 under -fsanitize reports -Wmaybe-uninitialized inside libstdc++'s
  # <regex> (std::function members of the NFA states), which cpp-httplib's
  # router and the service's input patterns instantiate: a false positive of
  # the sanitizer instrumentation (Release builds are clean).
  target_compile_options(sinsid_service PRIVATE -Wno-maybe-uninitialized)
endif()
list(APPEND SINSID_COMPONENTS sinsid_service)

# Distribution over MPI ranks (solvers/mpi, docs/fleet.md): optional; the
# CLI calls MPI only when mpirun/srun started it.
find_package(MPI COMPONENTS CXX QUIET)
option(SINSID_MPI "Build the MPI distribution layer (mpirun ... sinsid identify)" ${MPI_CXX_FOUND})
if(SINSID_MPI)
  if(NOT MPI_CXX_FOUND)
    message(FATAL_ERROR "SINSID_MPI=ON but no MPI found (Debian: libopenmpi-dev openmpi-bin)")
  endif()
  add_library(sinsid_mpi STATIC ${PROJECT_SOURCE_DIR}/solvers/mpi/mpi.cpp)
  target_include_directories(sinsid_mpi PUBLIC ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(sinsid_mpi PUBLIC sinsid_solvers PRIVATE MPI::MPI_CXX sinsid_flags)
  target_compile_definitions(sinsid_mpi PUBLIC SINSID_HAVE_MPI=1)
endif()

add_library(sinsid_core_all INTERFACE)
target_link_libraries(sinsid_core_all INTERFACE ${SINSID_COMPONENTS})
add_library(sinsid::core ALIAS sinsid_core_all)

add_subdirectory(tools)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
if(SINSID_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(SINSID_BUILD_FUZZ OR BUILD_TESTING)
  add_subdirectory(fuzz)  # libFuzzer targets, or corpus regression tests
endif()
