# libFuzzer targets, one per parser (built only with -DSINSID_BUILD_FUZZ=ON and
# clang++; scripts/fuzz-smoke.sh builds and runs them):
#   cmake -S . -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DSINSID_BUILD_FUZZ=ON \
#         -DBUILD_TESTING=OFF -DSINSID_BUILD_BENCH=OFF
#   cmake --build build-fuzz --target sinsid_fuzz
# The io and core sources are compiled once more with coverage instrumentation
# and ASan+UBSan (an object library private to the fuzz targets), so the
# project's own libraries in the same build tree stay uninstrumented.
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
foreach(t kf_gins gnss_ins_sim rtklib_pos csv tag npy drive_file)
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  target_link_libraries(fuzz_${t} PRIVATE sinsid_fuzz_io sinsid_flags)
  target_compile_options(fuzz_${t} PRIVATE ${fuzz_flags} -fsanitize=fuzzer)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address,undefined)
  add_dependencies(sinsid_fuzz fuzz_${t})
endforeach()
