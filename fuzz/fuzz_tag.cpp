// libFuzzer: RTKLIB time-tag parser; a parsed tag is also applied to a small
// CSV stream (the counter -> GPST mapping).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "io/text_parse.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace sinsid::io;
  auto tag = internal::ParseTimeTag(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.tag");
  if (!tag) return 0;
  static const auto maps = internal::ParseCsvMapping(
      R"({"columns": 7, "time": {"column": 6, "unit": "ms", "tag": "auto"},
          "imu": {"accel": {"columns": [0, 1, 2], "unit": "g"}, "gyro": {"columns": [3, 4, 5], "unit": "deg/s"}}})",
      "fuzz.json");
  LoadReport rep;
  Drive d;
  (void)internal::ParseCsvStream("0,0,1,0,0,0,100\n0,0,1,0,0,0,110\n0,0,1,0,0,0,120\n", "fuzz.csv", (*maps)[0],
                                 &*tag, {}, &rep, &d);
  return 0;
}
