#include "sinsid/noise/allan.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>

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

// P(a, x) = gamma(a, x) / Gamma(a): power series for x < a + 1, Lentz's
// continued fraction for Q = 1 - P otherwise (Abramowitz & Stegun 6.5.29, 6.5.31).
double RegularizedGammaP(double a, double x) {
  if (x <= 0.0) return 0.0;
  const double log_prefactor = -x + a * std::log(x) - std::lgamma(a);
  if (x < a + 1.0) {
    double term = 1.0 / a, sum = term;
    for (int k = 1; k < 10000; ++k) {
      term *= x / (a + k);
      sum += term;
      if (std::fabs(term) < std::fabs(sum) * 1e-16) break;
    }
    return std::min(1.0, sum * std::exp(log_prefactor));
  }
  const double tiny = 1e-300;
  double b = x + 1.0 - a, c = 1.0 / tiny, d = 1.0 / b, h = d;
  for (int i = 1; i < 10000; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::fabs(d) < tiny) d = tiny;
    c = b + an / c;
    if (std::fabs(c) < tiny) c = tiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (std::fabs(del - 1.0) < 1e-16) break;
  }
  return std::max(0.0, 1.0 - std::exp(log_prefactor) * h);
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
  // Mean (compensated sum), then the running sum of the centred signal.
  long double mean_acc = 0.0L;
  for (size_t k = 0; k < n; ++k) {
    if (!std::isfinite(y[k])) return BadInput("", static_cast<int64_t>(k + 1), "sample", "not a finite number");
    mean_acc += y[k];
  }
  const double mean = static_cast<double>(mean_acc / static_cast<long double>(n));
  Eigen::VectorXd theta(static_cast<Eigen::Index>(n + 1));
  theta[0] = 0.0;
  {
    double s = 0.0, c = 0.0;  // Kahan summation keeps theta exact to ~1 ulp
    for (size_t k = 0; k < n; ++k) {
      const double v = (y[k] - mean) - c;
      const double t = s + v;
      c = (t - s) - v;
      s = t;
      theta[static_cast<Eigen::Index>(k + 1)] = s;
    }
  }
  // Averaging factors.
  std::vector<size_t> ms;
  const size_t m_max = std::min(n / 2, static_cast<size_t>(std::floor(opt.max_m_fraction * static_cast<double>(n))));
  for (int j = 0;; ++j) {
    const double mf = std::round(std::pow(2.0, static_cast<double>(j) / opt.points_per_octave));
    if (mf > static_cast<double>(m_max)) break;
    const size_t m = static_cast<size_t>(mf);
    if (ms.empty() || m != ms.back()) ms.push_back(m);
  }
  AllanCurve curve;
  curve.rate_hz = rate_hz;
  curve.n_samples = n;
  curve.confidence = opt.confidence;
  const double tau0 = 1.0 / rate_hz;
  for (size_t m : ms) {
    const Eigen::Index L = static_cast<Eigen::Index>(n + 1 - 2 * m);
    const Eigen::Index mi = static_cast<Eigen::Index>(m);
    // Eigen's vectorised reduction over the three shifted views (fixed order: deterministic).
    const double ss = (theta.segment(2 * mi, L) - 2.0 * theta.segment(mi, L) + theta.segment(0, L)).squaredNorm();
    AllanPoint p;
    p.m = m;
    p.tau_s = static_cast<double>(m) * tau0;
    p.n_terms = static_cast<size_t>(L);
    p.avar = ss / (2.0 * static_cast<double>(m) * static_cast<double>(m) * static_cast<double>(L));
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
