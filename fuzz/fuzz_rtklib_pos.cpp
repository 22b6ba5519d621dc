// libFuzzer: RTKLIB .pos parser, strict and tolerant.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "io/text_parse.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace sinsid::io;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  for (bool tolerant : {false, true}) {
    LoadOptions opt;
    opt.tolerant = tolerant;
    LoadReport rep;
    std::vector<GnssEpoch> gnss;
    (void)internal::ParseRtklibPos(text, "fuzz.pos", opt, &rep, &gnss);
  }
  return 0;
}
