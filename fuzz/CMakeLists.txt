# Fuzz harnesses, one per parser. Two ways to build them:
# 1. libFuzzer targets (-DSINSID_BUILD_FUZZ=ON, clang++; scripts/fuzz-smoke.sh
#    builds and runs them for exploratory fuzzing):
#      cmake -S . -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DSINSID_BUILD_FUZZ=ON \
#            -DBUILD_TESTING=OFF -DSINSID_BUILD_BENCH=OFF
#      cmake --build build-fuzz --target sinsid_fuzz
#    The io and core sources are compiled once more with coverage instrumentation
#    and ASan+UBSan (an object library private to the fuzz targets), so the
#    project's own libraries in the same build tree stay uninstrumented.
# 2. Otherwise (any compiler, BUILD_TESTING): each harness is linked with
#    corpus_main.cpp and registered as a ctest test that replays the checked-in
#    corpus (tests/data/malformed/ and fuzz/corpus/<target>/, which keeps every
#    input a fuzz run ever crashed on). Deterministic; under the asan preset it
#    runs with the sanitizers.
set(sinsid_fuzz_targets kf_gins gnss_ins_sim rtklib_pos csv tag npy drive_file)
if(NOT SINSID_BUILD_FUZZ)
  add_library(sinsid_fuzz_corpus_main OBJECT corpus_main.cpp)  # compiled once for all harnesses
  target_link_libraries(sinsid_fuzz_corpus_main PRIVATE sinsid_flags)
  set_target_properties(sinsid_fuzz_corpus_main PROPERTIES SINSID_UBSAN_POINTER_CHECKS ON)
  foreach(t ${sinsid_fuzz_targets})
    add_executable(fuzz_${t}_corpus fuzz_${t}.cpp $<TARGET_OBJECTS:sinsid_fuzz_corpus_main>)
    target_include_directories(fuzz_${t}_corpus PRIVATE ${PROJECT_SOURCE_DIR}/src)
    target_link_libraries(fuzz_${t}_corpus PRIVATE sinsid::core sinsid_flags)
    sinsid_use_pch(fuzz_${t}_corpus exe)
    set_target_properties(fuzz_${t}_corpus PROPERTIES SINSID_UBSAN_POINTER_CHECKS ON)
    set(dirs ${PROJECT_SOURCE_DIR}/tests/data/malformed)
    if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t})
      list(APPEND dirs ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t})
    endif()
    add_test(NAME fuzz_corpus_${t} COMMAND fuzz_${t}_corpus ${dirs})
    set_tests_properties(fuzz_corpus_${t} PROPERTIES LABELS unit)
  endforeach()
  return()
endif()

if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "SINSID_BUILD_FUZZ needs clang++ (libFuzzer); got ${CMAKE_CXX_COMPILER_ID}")
endif()
set(fuzz_flags -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
file(GLOB fuzz_lib_srcs CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/io/*.cpp ${PROJECT_SOURCE_DIR}/src/core/*.cpp)
add_library(sinsid_fuzz_io OBJECT ${fuzz_lib_srcs})
target_include_directories(sinsid_fuzz_io PUBLIC ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/src ${XXHASH_INCLUDE_DIR})
target_link_libraries(sinsid_fuzz_io PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json OpenSSL::Crypto ${XXHASH_LIBRARY}
                      PRIVATE sinsid_flags)
target_compile_options(sinsid_fuzz_io PRIVATE ${fuzz_flags} -fsanitize=fuzzer-no-link)

add_custom_target(sinsid_fuzz)
foreach(t ${sinsid_fuzz_targets})
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  target_link_libraries(fuzz_${t} PRIVATE sinsid_fuzz_io sinsid_flags)
  target_compile_options(fuzz_${t} PRIVATE ${fuzz_flags} -fsanitize=fuzzer)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address,undefined)
  add_dependencies(sinsid_fuzz fuzz_${t})
endforeach()
