#pragma once
// Column codec of the report data (docs/report.md "Data encoding"): values are
// quantized to a stated resolution, delta coded, zigzag mapped, split into byte
// planes, deflated (zlib) and base64 encoded. web/report.js decodes with the
// browser's DecompressionStream("deflate").
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/core/status.hpp"

namespace sinsid::report::internal {

/// Encode `v` (NaN allowed: a gap) with resolution `scale` (> 0; coarsened
/// when the range would not fit 2^30 steps). Returns
/// {"n", "s" (scale), "o" (offset), "b" (bytes per value), "z" (base64 zlib)}.
Expected<nlohmann::json> EncodeColumn(const std::vector<double>& v, double scale);

/// Encoder fed one value at a time (large raw-rate columns without a double copy).
class ColumnEncoder {
 public:
  explicit ColumnEncoder(double scale, size_t reserve = 0);
  void Push(double x);
  [[nodiscard]] size_t size() const { return zz_.size(); }
  Expected<nlohmann::json> Finish();

 private:
  double scale_, offset_ = 0.0;
  bool have_offset_ = false;
  long long k_prev_ = 0;
  size_t finite_ = 0;
  long long max_abs_d_ = 0;
  double max_abs_k_ = 0.0;
  std::vector<uint32_t> zz_;  // zigzag deltas; kNanCode marks a gap
};

std::string Base64(const unsigned char* data, size_t n);

/// Resolution for display of a noisy signal: a quarter of the robust
/// sample-to-sample noise (median |x_i - x_{i-1}| / 0.954 ~ sigma sqrt(2)),
/// floored at `min_scale`, so quantization stays well below the noise.
double NoiseResolution(const std::vector<double>& sample, double min_scale);

}  // namespace sinsid::report::internal
