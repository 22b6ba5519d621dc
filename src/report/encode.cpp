#include "report/encode.hpp"

#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace sinsid::report::internal {
namespace {
constexpr uint32_t kNanCode = 0xFFFFFFFFu;  // also the all-ones value of a narrower plane set
constexpr double kMaxSteps = 1073741824.0;  // 2^30: deltas then fit in int32 after zigzag
constexpr double kMaxK = 4503599627370496.0;  // 2^52
}  // namespace

std::string Base64(const unsigned char* data, size_t n) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((n + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < n; i += 3) {
    const uint32_t v = (uint32_t{data[i]} << 16) | (uint32_t{data[i + 1]} << 8) | data[i + 2];
    out.push_back(kAlphabet[(v >> 18) & 63]);
    out.push_back(kAlphabet[(v >> 12) & 63]);
    out.push_back(kAlphabet[(v >> 6) & 63]);
    out.push_back(kAlphabet[v & 63]);
  }
  if (i < n) {
    uint32_t v = uint32_t{data[i]} << 16;
    if (i + 1 < n) v |= uint32_t{data[i + 1]} << 8;
    out.push_back(kAlphabet[(v >> 18) & 63]);
    out.push_back(kAlphabet[(v >> 12) & 63]);
    out.push_back(i + 1 < n ? kAlphabet[(v >> 6) & 63] : '=');
    out.push_back('=');
  }
  return out;
}

ColumnEncoder::ColumnEncoder(double scale, size_t reserve) : scale_(scale) { zz_.reserve(reserve); }

void ColumnEncoder::Push(double x) {
  if (!std::isfinite(x)) {
    zz_.push_back(kNanCode);
    return;
  }
  ++finite_;
  if (!have_offset_) {
    offset_ = x;
    have_offset_ = true;
  }
  const double kd = std::nearbyint((x - offset_) / scale_);
  // k is summed in double precision by the decoder: exact below 2^53.
  max_abs_k_ = std::max(max_abs_k_, std::fabs(kd));
  const long long k = static_cast<long long>(std::clamp(kd, -kMaxK, kMaxK));
  const long long d = k - k_prev_;
  k_prev_ = k;
  max_abs_d_ = std::max(max_abs_d_, d >= 0 ? d : -d);
  // zigzag: 0, -1, 1, -2, ... -> 0, 1, 2, 3, ...
  const auto z = static_cast<uint64_t>(d >= 0 ? 2 * d : -2 * d - 1);
  zz_.push_back(static_cast<uint32_t>(std::min<uint64_t>(z, kNanCode - 1)));
}

Expected<nlohmann::json> ColumnEncoder::Finish() {
  if (max_abs_k_ >= kMaxK || max_abs_d_ >= static_cast<long long>(kMaxSteps)) {
    return Error{ErrorCode::kInternal, "report", 0, "", "column steps exceed 2^30 (or range 2^52) of its resolution"};
  }
  uint32_t max_z = 0;
  for (uint32_t z : zz_) {
    if (z != kNanCode) max_z = std::max(max_z, z);
  }
  // Planes: 1, 2 or 4 bytes per value; the all-ones value of the width is NaN.
  int nb = 4;
  if (max_z < 0xFFu) nb = 1;
  else if (max_z < 0xFFFFu) nb = 2;
  const size_t n = zz_.size();
  std::vector<unsigned char> planes(n * static_cast<size_t>(nb));
  for (int p = 0; p < nb; ++p) {
    unsigned char* dst = planes.data() + static_cast<size_t>(p) * n;
    const int shift = 8 * p;
    for (size_t i = 0; i < n; ++i) dst[i] = static_cast<unsigned char>(zz_[i] >> shift);
  }
  std::vector<uint32_t>().swap(zz_);
  uLongf out_len = compressBound(static_cast<uLong>(planes.size()));
  std::vector<unsigned char> z(out_len);
  if (compress2(z.data(), &out_len, planes.data(), static_cast<uLong>(planes.size()), 6) != Z_OK) {
    return Error{ErrorCode::kInternal, "report", 0, "", "zlib compress2 failed"};
  }
  nlohmann::json j;
  j["n"] = n;
  j["f"] = finite_;  // finite values: a series without any is not drawn
  j["s"] = scale_;
  j["o"] = offset_;
  j["b"] = nb;
  j["z"] = Base64(z.data(), out_len);
  return j;
}

Expected<nlohmann::json> EncodeColumn(const std::vector<double>& v, double scale) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (double x : v) {
    if (std::isfinite(x)) lo = std::min(lo, x), hi = std::max(hi, x);
  }
  // Coarsen the resolution when the range would not fit (deltas in int32).
  if (hi > lo) scale = std::max(scale, (hi - lo) / (kMaxSteps / 2));
  ColumnEncoder e(scale, v.size());
  for (double x : v) e.Push(x);
  return e.Finish();
}

double NoiseResolution(const std::vector<double>& sample, double min_scale) {
  std::vector<double> d;
  d.reserve(sample.size());
  for (size_t i = 1; i < sample.size(); ++i) {
    const double x = std::fabs(sample[i] - sample[i - 1]);
    if (std::isfinite(x) && x > 0) d.push_back(x);
  }
  if (d.empty()) return min_scale;
  std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
  // median |N(0, 2 sigma^2)| = 0.6745 sqrt(2) sigma = 0.954 sigma
  const double sigma = d[d.size() / 2] / 0.954;
  return std::max(min_scale, sigma / 4.0);
}

}  // namespace sinsid::report::internal
