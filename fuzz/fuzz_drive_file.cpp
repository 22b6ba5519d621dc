// libFuzzer: binary drive reader (ReadDriveFile takes a path: the input is
// written to a per-process scratch file first).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

#include "sinsid/io/drive_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = "/tmp/sinsid_fuzz_drive_" + std::to_string(getpid()) + ".sdrv";
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  if (size > 0) std::fwrite(data, 1, size, f);
  std::fclose(f);
  (void)sinsid::io::ReadDriveFile(path);
  return 0;
}
