#include "sinsid/noise/allan.hpp"

#include "sinsid/sensor/statistics.hpp"

#include <Eigen/Core>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <new>
#include <vector>

namespace sinsid::noise {

PowerLawNoise NoiseTypeFromAvarSlope(double mu) {
  if (mu < -1.5) return PowerLawNoise::kQuantization;
  if (mu < -0.5) return PowerLawNoise::kWhiteRate;
  if (mu < 0.5) return PowerLawNoise::kFlickerRate;
  return PowerLawNoise::kRandomWalkRate;
}

const char* ToString(PowerLawNoise t) {
  switch (t) {
    case PowerLawNoise::kQuantization: return "quantization (white PM)";
    case PowerLawNoise::kWhiteRate: return "white rate (white FM)";
    case PowerLawNoise::kFlickerRate: return "flicker rate (flicker FM)";
    case PowerLawNoise::kRandomWalkRate: return "rate random walk (RW FM)";
  }
  return "?";
}

// NIST SP 1065 (Riley 2008), Table 5: simple EDF approximations for the
// overlapping ADEV. N is the number of frequency (rate) samples, m the
// averaging factor.
double OverlappingAvarEdf(size_t n_samples, size_t m_factor, PowerLawNoise type) {
  const double N = static_cast<double>(n_samples), m = static_cast<double>(m_factor);
  double edf = 1.0;
  switch (type) {
    case PowerLawNoise::kQuantization:
      edf = (N + 1.0) * (N - 2.0 * m) / (2.0 * (N - m));
      break;
    case PowerLawNoise::kWhiteRate:
      edf = (3.0 * (N - 1.0) / (2.0 * m) - 2.0 * (N - 2.0) / N) * 4.0 * m * m / (4.0 * m * m + 5.0);
      break;
    case PowerLawNoise::kFlickerRate:
      edf = m_factor == 1 ? 2.0 * (N - 2.0) / (2.3 * N - 4.9) : 5.0 * N * N / (4.0 * m * (N + 3.0 * m));
      break;
    case PowerLawNoise::kRandomWalkRate:
      edf = (N - 2.0) / m * ((N - 1.0) * (N - 1.0) - 3.0 * m * (N - 1.0) + 4.0 * m * m) /
            ((N - 3.0) * (N - 3.0));
      break;
  }
  if (!std::isfinite(edf)) return 1.0;
  return std::max(edf, 1.0);
}

// P(a, x) = 1 - Q(a, x); Q is the primary-processing stage's implementation
// (series / Lentz continued fraction, Abramowitz & Stegun 6.5.29, 6.5.31).
double RegularizedGammaP(double a, double x) {
  if (x <= 0.0) return 0.0;
  return std::clamp(1.0 - sensor::RegularizedGammaQ(a, x), 0.0, 1.0);
}

double ChiSquareQuantile(double p, double nu) {
  if (!(p > 0.0) || !(p < 1.0) || !(nu > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  if (nu > 200.0) {
    // Wilson-Hilferty: (x/nu)^(1/3) ~ N(1 - 2/(9 nu), 2/(9 nu)); relative error
    // < 1e-4 here, and it keeps 10^7-sample curves fast. z from the normal
    // quantile by bisection on erfc.
    double lo = -40.0, hi = 40.0;
    for (int it = 0; it < 200 && hi - lo > 1e-13; ++it) {
      const double mid = 0.5 * (lo + hi);
      if (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p) lo = mid; else hi = mid;
    }
    const double z = 0.5 * (lo + hi), h = 2.0 / (9.0 * nu);
    const double c = 1.0 - h + z * std::sqrt(h);
    return nu * c * c * c;
  }
  // Bracket, then bisect (monotone CDF; ~100 iterations to 1e-14).
  double lo = 0.0, hi = std::max(1.0, nu);
  while (RegularizedGammaP(0.5 * nu, 0.5 * hi) < p) hi *= 2.0;
  for (int it = 0; it < 200 && hi - lo > 1e-14 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (RegularizedGammaP(0.5 * nu, 0.5 * mid) < p) lo = mid; else hi = mid;
  }
  return 0.5 * (lo + hi);
}

bool AllanOptions::IsValid(std::string* why) const {
  if (points_per_octave < 1 || points_per_octave > 64) {
    if (why) *why = "points_per_octave must be in [1, 64]";
    return false;
  }
  if (!(max_m_fraction > 0.0) || max_m_fraction > 0.5) {
    if (why) *why = "max_m_fraction must be in (0, 0.5]";
    return false;
  }
  if (!(confidence > 0.0) || !(confidence < 1.0)) {
    if (why) *why = "confidence must be in (0, 1)";
    return false;
  }
  return true;
}

namespace {

// Scratch array of doubles for the running sum (80 MB at 10^7 samples). On
// Linux it is 2 MiB aligned and advised for transparent huge pages: with
// 4 KiB pages the first-touch page faults alone cost ~200 ms on a VM.
class ScratchArray {
 public:
  explicit ScratchArray(size_t n) {
    constexpr size_t kAlign = size_t{2} << 20;
    const size_t bytes = std::max<size_t>(kAlign, (n * sizeof(double) + kAlign - 1) / kAlign * kAlign);
    data_ = static_cast<double*>(std::aligned_alloc(kAlign, bytes));
    if (!data_) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    madvise(data_, bytes, MADV_HUGEPAGE);  // advisory; failure only costs time
#endif
  }
  ~ScratchArray() { std::free(data_); }
  ScratchArray(const ScratchArray&) = delete;
  ScratchArray& operator=(const ScratchArray&) = delete;
  double& operator[](size_t i) { return data_[i]; }
  [[nodiscard]] const double* data() const { return data_; }

 private:
  double* data_ = nullptr;
};

// sum_k (c_k - 2 b_k + a_k)^2 over len terms with 8 independent accumulators
// (vectorisable without reassociation) combined in a fixed order. Built for
// AVX2 and baseline x86-64 (runtime dispatch); both clones perform the same
// IEEE operations in the same order (no FMA: ISO C++ mode disables
// contraction), so the result is bitwise identical on every CPU.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) && \
    !defined(__SANITIZE_ADDRESS__)
__attribute__((target_clones("avx2", "default")))
#endif
double SumSquaredSecondDifferences(const double* a, const double* b, const double* c, size_t len) {
  double acc[8] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
  size_t k = 0;
  for (; k + 8 <= len; k += 8)
    for (size_t j = 0; j < 8; ++j) {
      const double d = (c[k + j] + a[k + j]) - 2.0 * b[k + j];
      acc[j] += d * d;
    }
  double tail = 0.0;
  for (; k < len; ++k) {
    const double d = (c[k] + a[k]) - 2.0 * b[k];
    tail += d * d;
  }
  return ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail;
}

void SetInterval(double confidence, PowerLawNoise type, size_t n, AllanPoint* p) {
  p->edf_noise = type;
  p->edf = OverlappingAvarEdf(n, p->m, type);
  const double alpha = 1.0 - confidence;
  // AVAR * edf / AVAR_true ~ chi2(edf)  =>  AVAR_true in [AVAR edf / chi2_hi, AVAR edf / chi2_lo].
  const double chi_hi = ChiSquareQuantile(1.0 - 0.5 * alpha, p->edf);
  const double chi_lo = ChiSquareQuantile(0.5 * alpha, p->edf);
  p->adev_lo = std::sqrt(p->avar * p->edf / chi_hi);
  p->adev_hi = std::sqrt(p->avar * p->edf / chi_lo);
}

}  // namespace

std::vector<double> EmpiricalAvarSlope(const AllanCurve& curve) {
  const auto& pts = curve.points;
  std::vector<double> mu(pts.size(), -1.0);
  if (pts.size() < 2) return mu;
  for (size_t i = 0; i < pts.size(); ++i) {
    // Neighbours about one octave away on each side (the curve is noisy at large tau).
    size_t a = i, b = i;
    while (a > 0 && pts[a].tau_s > 0.5 * pts[i].tau_s) --a;
    while (b + 1 < pts.size() && pts[b].tau_s < 2.0 * pts[i].tau_s) ++b;
    if (a == b) continue;
    const double d = std::log(pts[b].tau_s / pts[a].tau_s);
    if (pts[a].avar > 0.0 && pts[b].avar > 0.0) mu[i] = std::log(pts[b].avar / pts[a].avar) / d;
  }
  return mu;
}

void UpdateConfidenceIntervals(const std::vector<double>& avar_slope, AllanCurve* curve) {
  for (size_t i = 0; i < curve->points.size() && i < avar_slope.size(); ++i)
    SetInterval(curve->confidence, NoiseTypeFromAvarSlope(avar_slope[i]), curve->n_samples, &curve->points[i]);
}

Expected<AllanCurve> ComputeAllanDeviation(const double* y, size_t n, double rate_hz, const AllanOptions& opt) {
  std::string why;
  if (!opt.IsValid(&why)) return Error{ErrorCode::kBadUsage, "", 0, "allan", why};
  if (!(rate_hz > 0.0) || !std::isfinite(rate_hz))
    return Error{ErrorCode::kBadUsage, "", 0, "rate_hz", "sample rate must be positive"};
  if (n < 8) return BadInput("", 0, "samples", "need at least 8 samples for an Allan curve, got " + std::to_string(n));
  // Centre the signal (docs/noise.md sec. 1): AVAR is invariant to the mean
  // (the second difference cancels a linear trend of theta exactly), so the
  // mean only has to keep theta small; y - y[0] is exact for samples within a
  // factor 2 of y[0] (Sterbenz), so a 9.8 m/s^2 offset costs no digits.
  const Eigen::Map<const Eigen::ArrayXd> yv(y, static_cast<Eigen::Index>(n));
  if (!yv.allFinite()) {
    size_t k = 0;
    while (std::isfinite(y[k])) ++k;
    return BadInput("", static_cast<int64_t>(k + 1), "sample", "not a finite number");
  }
  const double y0 = y[0];
  const double mean_dev = (yv - y0).sum() / static_cast<double>(n);
  // theta_k = sum_{j<k} (y_j - mean): plain double running sum. Its values
  // stay ~ sigma sqrt(n) for noise, so the rounding of one add (~1e-16
  // relative to theta) is far below the second differences (test
  // Allan.PrecisionWithLargeMean: 1e-8 against a long-double reference, with
  // a 9.8 m/s^2 mean and with a strong ramp).
  ScratchArray theta(n + 1);
  theta[0] = 0.0;
  for (size_t k = 0; k < n; ++k) theta[k + 1] = theta[k] + ((y[k] - y0) - mean_dev);
  // Averaging factors.
  std::vector<size_t> ms;
  const size_t m_max = std::min(n / 2, static_cast<size_t>(std::floor(opt.max_m_fraction * static_cast<double>(n))));
  for (int j = 0;; ++j) {
    const double mf = std::round(std::pow(2.0, static_cast<double>(j) / opt.points_per_octave));
    if (mf > static_cast<double>(m_max)) break;
    const size_t m = static_cast<size_t>(mf);
    if (ms.empty() || m != ms.back()) ms.push_back(m);
  }
  // Sum of squared second differences for every m, blocked over k: a block
  // theta[k0, k0 + B) is shared by all m while it is in cache, and for octave
  // spacing theta[k0 + 2m, ..) of one m is theta[k0 + m', ..) of the next
  // (m' = 2m), so the memory traffic per block is ~(number of distinct
  // offsets) x B instead of 3 x B per m (the plain loop is memory-bound at
  // 10^7 samples). Block partial sums are accumulated with Kahan compensation.
  constexpr size_t kBlock = 8192;
  std::vector<double> ss(ms.size(), 0.0), ss_c(ms.size(), 0.0);
  const size_t L0 = n + 1 - 2 * ms.front();  // longest range (smallest m)
  for (size_t k0 = 0; k0 < L0; k0 += kBlock) {
    for (size_t i = 0; i < ms.size(); ++i) {
      const size_t m = ms[i], L = n + 1 - 2 * m;
      if (k0 >= L) break;  // L decreases with m
      const size_t len = std::min(kBlock, L - k0);
      const double part = SumSquaredSecondDifferences(theta.data() + k0, theta.data() + k0 + m, theta.data() + k0 + 2 * m, len);
      const double v = part - ss_c[i];
      const double t = ss[i] + v;
      ss_c[i] = (t - ss[i]) - v;
      ss[i] = t;
    }
  }
  AllanCurve curve;
  curve.rate_hz = rate_hz;
  curve.n_samples = n;
  curve.confidence = opt.confidence;
  const double tau0 = 1.0 / rate_hz;
  for (size_t i = 0; i < ms.size(); ++i) {
    const size_t m = ms[i], L = n + 1 - 2 * m;
    AllanPoint p;
    p.m = m;
    p.tau_s = static_cast<double>(m) * tau0;
    p.n_terms = L;
    p.avar = ss[i] / (2.0 * static_cast<double>(m) * static_cast<double>(m) * static_cast<double>(L));
    p.adev = std::sqrt(p.avar);
    curve.points.push_back(p);
  }
  // Initial intervals from the empirical slope, limited to [-1, +1]: the
  // white-PM EDF (~n/2 at every m) must come from a fitted model, not from a
  // noisy slope at the long-tau end (docs/noise.md sec. 1).
  std::vector<double> mu = EmpiricalAvarSlope(curve);
  for (double& v : mu) v = std::clamp(v, -1.0, 1.0);
  UpdateConfidenceIntervals(mu, &curve);
  return curve;
}

}  // namespace sinsid::noise
