// libFuzzer: gnss-ins-sim folder parser from buffers. The input is split at
// NUL bytes into time.csv, gyro-0.csv, accel-0.csv, gps_time.csv, gps-0.csv,
// gps_visibility.csv and truth/meta.json (missing parts are empty).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "io/text_parse.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace sinsid::io;
  std::string_view rest(reinterpret_cast<const char*>(data), size);
  std::string_view part[7];
  for (int i = 0; i < 7; ++i) {
    const size_t z = rest.find('\0');
    part[i] = rest.substr(0, z);
    rest = z == std::string_view::npos ? std::string_view() : rest.substr(z + 1);
  }
  internal::GnssInsSimTexts in;
  in.folder = "fuzz";
  in.time = part[0];
  in.gyro = part[1];
  in.accel = part[2];
  in.gps_time = part[3];
  in.gps = part[4];
  in.visibility = part[5];
  if (!part[6].empty()) in.meta_json = part[6];
  for (bool tolerant : {false, true}) {
    LoadOptions opt;
    opt.tolerant = tolerant;
    LoadReport rep;
    Drive d;
    (void)internal::ParseGnssInsSim(in, opt, &d, &rep);
  }
  return 0;
}
