// libFuzzer: NumPy .npy reader (comma2k19).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "io/text_parse.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto a = sinsid::io::internal::ParseNpy(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.npy");
  if (a && a->rows > 0 && a->cols > 0) (void)a->at(a->rows - 1, a->cols - 1);
  return 0;
}
