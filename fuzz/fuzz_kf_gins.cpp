// libFuzzer: KF-GINS IMU and GNSS text parsers, strict and tolerant.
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
    ImuSeries imu;
    (void)internal::ParseKfGinsImu(text, "fuzz_imu.txt", opt, &rep, &imu);
    std::vector<GnssEpoch> gnss;
    (void)internal::ParseKfGinsGnss(text, "fuzz_gnss.txt", opt, &rep, &gnss);
  }
  return 0;
}
