#pragma once
// Overlapping Allan variance of a rate-type signal (gyro rate rad/s or
// specific force m/s^2) with chi-square confidence intervals from the
// equivalent degrees of freedom (IEEE Std 952-1997 Annex C; EDF approximations
// of Howe, Allan & Barnes 1981 as tabulated in NIST SP 1065, sec. 5.2.4).
//
//   theta_k = sum_{j<k} (y_j - mean(y)),  k = 0..N   (integrated signal / tau0)
//   AVAR(m) = 1 / (2 m^2 (N + 1 - 2m)) * sum_{k=0}^{N-2m} (theta_{k+2m} - 2 theta_{k+m} + theta_k)^2
//
// tau = m * tau0. Units: AVAR in the signal's unit squared ((rad/s)^2 or
// (m/s^2)^2), ADEV in the signal's unit. The mean is removed first (it does
// not change AVAR; it keeps the running sum small, see docs/noise.md sec. 1).
#include <cstddef>
#include <string>
#include <vector>

#include "sinsid/core/status.hpp"

namespace sinsid::noise {

/// Power-law noise type that dominates at a cluster time, by its AVAR log-log
/// slope mu (AVAR ~ tau^mu). Names in gyro terms (frequency-metrology name).
enum class PowerLawNoise {
  kQuantization,    ///< mu = -2 (white PM): quantization / angle white noise
  kWhiteRate,       ///< mu = -1 (white FM): angle / velocity random walk
  kFlickerRate,     ///< mu =  0 (flicker FM): bias instability
  kRandomWalkRate,  ///< mu = +1 (random-walk FM): rate random walk (also used for mu >= 1)
};
/// Nearest type for an AVAR slope mu (boundaries at -1.5, -0.5, +0.5).
PowerLawNoise NoiseTypeFromAvarSlope(double mu);
const char* ToString(PowerLawNoise t);

/// EDF of the overlapping AVAR at averaging factor m for n rate samples
/// (SP 1065 Table 5 approximations). Always >= 1.
double OverlappingAvarEdf(size_t n, size_t m, PowerLawNoise type);

/// Chi-square quantile: x with P(chi2_nu <= x) = p; nu > 0 need not be an integer.
double ChiSquareQuantile(double p, double nu);
/// Regularized lower incomplete gamma P(a, x) (a > 0, x >= 0).
double RegularizedGammaP(double a, double x);

struct AllanOptions {
  /// Cluster-time spacing: averaging factors m = round(2^(j / points_per_octave)),
  /// duplicates removed. 1 = octave spacing.
  int points_per_octave = 4;
  /// Largest m as a fraction of n (m <= max_m_fraction * n, never above n/2).
  double max_m_fraction = 0.25;
  /// Two-sided confidence level of the intervals (0.683 = 1 sigma).
  double confidence = 0.683;
  [[nodiscard]] bool IsValid(std::string* why) const;
};

struct AllanPoint {
  size_t m = 0;           ///< averaging factor
  double tau_s = 0.0;     ///< cluster time m * tau0
  double avar = 0.0;      ///< overlapping Allan variance (unit^2)
  double adev = 0.0;      ///< sqrt(avar)
  size_t n_terms = 0;     ///< number of overlapping second differences, n + 1 - 2m
  double edf = 0.0;       ///< equivalent degrees of freedom used for the interval
  PowerLawNoise edf_noise = PowerLawNoise::kWhiteRate;  ///< noise type assumed for the EDF
  double adev_lo = 0.0;   ///< lower bound of the confidence interval
  double adev_hi = 0.0;   ///< upper bound
};

struct AllanCurve {
  double rate_hz = 0.0;
  size_t n_samples = 0;
  double confidence = 0.683;
  std::vector<AllanPoint> points;
};

/// Overlapping Allan deviation of `y` (n samples at rate_hz). Intervals use the
/// EDF of the noise type given by the empirical local slope of the curve;
/// UpdateConfidenceIntervals() refines them from a fitted model.
/// Errors: fewer than 8 samples, non-finite sample (names the 1-based sample), bad options.
Expected<AllanCurve> ComputeAllanDeviation(const double* y, size_t n, double rate_hz,
                                           const AllanOptions& opt = {});

/// Recompute edf/adev_lo/adev_hi for the noise type implied by the AVAR
/// log-log slope mu[i] at each point (e.g. of a fitted model).
void UpdateConfidenceIntervals(const std::vector<double>& avar_slope, AllanCurve* curve);

/// Local log-log slope of AVAR at each point, by central differences over
/// neighbours about one octave away (one-sided at the ends).
std::vector<double> EmpiricalAvarSlope(const AllanCurve& curve);

}  // namespace sinsid::noise
