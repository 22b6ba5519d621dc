find_package(benchmark REQUIRED)
file(GLOB bench_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(bench_srcs)
  # Not part of `all` (the test command does not need it):
  #   cmake --build --preset release --target sinsid_bench
  add_executable(sinsid_bench EXCLUDE_FROM_ALL ${bench_srcs})
  target_link_libraries(sinsid_bench PRIVATE sinsid::core benchmark::benchmark benchmark::benchmark_main sinsid_flags)
  sinsid_use_pch(sinsid_bench exe)
endif()
if(TARGET sinsid_bench)
  target_compile_definitions(sinsid_bench PRIVATE SINSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             SINSID_CLI="$<TARGET_FILE:sinsid>")
  add_dependencies(sinsid_bench sinsid)  # the CLI cases run it
endif()
