// libFuzzer: CSV mapping JSON + data parser. Input: mapping JSON, a NUL byte,
// then the data text (without NUL: the whole input is the mapping).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "io/text_parse.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace sinsid::io;
  const std::string_view all(reinterpret_cast<const char*>(data), size);
  const size_t z = all.find('\0');
  auto maps = internal::ParseCsvMapping(all.substr(0, z), "fuzz.json");
  if (!maps || z == std::string_view::npos) return 0;
  const std::string_view text = all.substr(z + 1);
  for (const auto& m : *maps) {
    for (bool tolerant : {false, true}) {
      LoadOptions opt;
      opt.tolerant = tolerant;
      LoadReport rep;
      Drive d;
      (void)internal::ParseCsvStream(text, "fuzz.csv", m, nullptr, opt, &rep, &d);
    }
  }
  return 0;
}
