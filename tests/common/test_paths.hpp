#pragma once
// Paths of shared data sets and test outputs; tests that need shared data
// call SINSID_REQUIRE_DATASET and skip cleanly when it is absent.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace sinsid::test {

inline std::filesystem::path SharedDatasets() {
  if (const char* env = std::getenv("SINSID_SHARED_DATASETS")) return env;
  return SINSID_SHARED_DATASETS;
}
inline std::filesystem::path SourceDir() { return SINSID_SOURCE_DIR; }
/// A fresh, empty scratch folder for one test (under the build tree).
inline std::filesystem::path ScratchDir(const std::string& name) {
  auto p = std::filesystem::path(SINSID_BINARY_DIR) / "test_scratch" / name;
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p;
}

}  // namespace sinsid::test

#define SINSID_REQUIRE_DATASET(rel)                                                     \
  do {                                                                                  \
    if (!std::filesystem::exists(::sinsid::test::SharedDatasets() / (rel)))             \
      GTEST_SKIP() << "shared data set absent: " << (::sinsid::test::SharedDatasets() / (rel)); \
  } while (0)
