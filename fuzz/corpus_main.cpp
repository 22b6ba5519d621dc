// Corpus replay driver for the fuzz harnesses, for compilers without libFuzzer
// (the normal gcc builds). Runs LLVMFuzzerTestOneInput once on every file named
// on the command line or found (non-recursively) in a named directory, so the
// checked-in corpus (tests/data/malformed/, fuzz/corpus/<target>/) runs as a
// deterministic ctest regression test, under ASan+UBSan in the asan preset.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace {

int RunOne(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "%s: cannot open\n", p.c_str());
    return 1;
  }
  const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // A copy in an exactly-sized heap block so ASan sees reads past the end.
  std::vector<uint8_t> buf(bytes.begin(), bytes.end());
  (void)LLVMFuzzerTestOneInput(buf.empty() ? nullptr : buf.data(), buf.size());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  int failures = 0;
  size_t inputs = 0;
  for (int i = 1; i < argc; ++i) {
    const std::filesystem::path arg(argv[i]);
    std::error_code ec;
    if (std::filesystem::is_directory(arg, ec)) {
      std::vector<std::filesystem::path> files;
      for (const auto& e : std::filesystem::directory_iterator(arg)) {
        if (e.is_regular_file()) files.push_back(e.path());
      }
      std::sort(files.begin(), files.end());  // fixed order: deterministic runs
      for (const auto& f : files) {
        failures += RunOne(f);
        ++inputs;
      }
    } else {
      failures += RunOne(arg);
      ++inputs;
    }
  }
  std::printf("%zu inputs, %d unreadable\n", inputs, failures);
  return failures == 0 && inputs > 0 ? 0 : 1;
}
