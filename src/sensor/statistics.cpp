#include "sinsid/sensor/statistics.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <vector>

#include "sinsid/core/conventions.hpp"

namespace sinsid::sensor {

double NormalCdf(double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); }

double NormalUpperQuantile(double p_upper) {
  assert(p_upper > 0.0 && p_upper < 1.0);
  // Bisection on the upper tail 0.5 erfc(z / sqrt 2), monotone decreasing.
  double lo = -40.0, hi = 40.0;
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (0.5 * std::erfc(mid / std::sqrt(2.0)) > p_upper) lo = mid; else hi = mid;
  }
  return 0.5 * (lo + hi);
}

double RegularizedGammaQ(double a, double x) {
  assert(a > 0.0);
  if (x <= 0.0) return 1.0;
  const double log_prefactor = -x + a * std::log(x) - std::lgamma(a);
  if (x < a + 1.0) {
    // Series for P(a, x) = e^-x x^a / Gamma(a+1) * sum_n x^n / ((a+1)...(a+n)).
    double term = 1.0 / a, sum = term, ap = a;
    for (int n = 0; n < 10000; ++n) {
      ap += 1.0;
      term *= x / ap;
      sum += term;
      if (std::fabs(term) < std::fabs(sum) * 1e-17) break;
    }
    return 1.0 - sum * std::exp(log_prefactor);
  }
  // Continued fraction for Q(a, x) (modified Lentz).
  constexpr double kTiny = 1e-300;
  double b = x + 1.0 - a, c = 1.0 / kTiny, d = 1.0 / b, h = d;
  for (int i = 1; i < 10000; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::fabs(d) < kTiny) d = kTiny;
    c = b + an / c;
    if (std::fabs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (std::fabs(del - 1.0) < 1e-16) break;
  }
  return std::exp(log_prefactor) * h;
}

double ChiSquareUpperTail(double x, double dof) { return RegularizedGammaQ(0.5 * dof, 0.5 * x); }

double ChiSquareUpperQuantile(double p_upper, double dof) {
  assert(p_upper > 0.0 && p_upper < 1.0 && dof > 0.0);
  double lo = 0.0, hi = std::max(1.0, dof);
  while (ChiSquareUpperTail(hi, dof) > p_upper) hi *= 2.0;
  for (int it = 0; it < 200 && hi - lo > 1e-13 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (ChiSquareUpperTail(mid, dof) > p_upper) lo = mid; else hi = mid;
  }
  return 0.5 * (lo + hi);
}

double RegularizedBeta(double a, double b, double x) {
  assert(a > 0.0 && b > 0.0);
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  if (x > (a + 1.0) / (a + b + 2.0)) return 1.0 - RegularizedBeta(b, a, 1.0 - x);
  // I_x(a, b) = x^a (1-x)^b / (a B(a, b)) / (1 + d_1 / (1 + d_2 / (1 + ...))),
  //   d_2m+1 = -(a+m)(a+b+m) x / ((a+2m)(a+2m+1)),  d_2m = m(b-m) x / ((a+2m-1)(a+2m))
  // (Abramowitz & Stegun 26.5.8), evaluated by the modified Lentz method.
  const double log_prefactor = a * std::log(x) + b * std::log1p(-x) - std::log(a) -
                               (std::lgamma(a) + std::lgamma(b) - std::lgamma(a + b));
  // Continued fraction f = 0 + a_1/(1 + a_2/(1 + ...)), a_1 = 1, a_j = d_{j-1}.
  constexpr double kTiny = 1e-300;
  double f = kTiny, c = kTiny, d = 0.0;
  for (int j = 1; j < 10000; ++j) {
    const int n = j - 1;  // index of d_n in a_j = d_n
    const int m = n / 2;
    const double num = n == 0       ? 1.0
                       : n % 2 == 0 ? m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m))
                                    : -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0));
    d = 1.0 + num * d;
    if (std::fabs(d) < kTiny) d = kTiny;
    d = 1.0 / d;
    c = 1.0 + num / c;
    if (std::fabs(c) < kTiny) c = kTiny;
    const double delta = c * d;
    f *= delta;
    if (j > 1 && std::fabs(delta - 1.0) < 1e-16) break;
  }
  return std::exp(log_prefactor) * f;
}

double StudentTSquaredUpperTail(double x, double dof) {
  assert(dof > 0.0);
  if (x <= 0.0) return 1.0;
  return RegularizedBeta(0.5 * dof, 0.5, dof / (dof + x));
}

double StudentTSquaredUpperQuantile(double p_upper, double dof) {
  assert(p_upper > 0.0 && p_upper < 1.0 && dof > 0.0);
  double lo = 0.0, hi = 1.0;
  while (StudentTSquaredUpperTail(hi, dof) > p_upper) hi *= 2.0;
  for (int it = 0; it < 200 && hi - lo > 1e-13 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (StudentTSquaredUpperTail(mid, dof) > p_upper) lo = mid; else hi = mid;
  }
  return 0.5 * (lo + hi);
}

double CramerVonMisesAsymptoticCdf(double x) {
  if (x <= 0.0) return 0.0;
  double sum = 0.0;
  for (int k = 0; k < 200; ++k) {
    const double y = 4.0 * k + 1.0;
    const double q = y * y / (16.0 * x);
    if (q > 700.0) break;  // exp(-q) K(q) underflows; later terms are smaller still
    const double coef = std::exp(std::lgamma(k + 0.5) - std::lgamma(k + 1.0)) /
                        (std::pow(kPi, 1.5) * std::sqrt(x));
    const double term = coef * std::sqrt(y) * std::exp(-q) * std::cyl_bessel_k(0.25, q);
    sum += term;
    if (term < 1e-16) break;
  }
  return std::min(sum, 1.0);
}

double CramerVonMisesUpperQuantile(double p_upper) {
  assert(p_upper >= 1e-9 && p_upper <= 0.5);
  double lo = 0.01, hi = 6.0;
  for (int it = 0; it < 100; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (1.0 - CramerVonMisesAsymptoticCdf(mid) > p_upper) lo = mid; else hi = mid;
  }
  return 0.5 * (lo + hi);
}

double CramerVonMisesNormal(std::span<const double> z) {
  std::vector<double> s(z.begin(), z.end());
  std::sort(s.begin(), s.end());
  const double n = static_cast<double>(s.size());
  if (s.empty()) return 0.0;
  double w2 = 1.0 / (12.0 * n);
  for (size_t i = 0; i < s.size(); ++i) {
    const double d = NormalCdf(s[i]) - (2.0 * static_cast<double>(i) + 1.0) / (2.0 * n);
    w2 += d * d;
  }
  return w2;
}

NormalBinning::NormalBinning(int bins) : bins_(std::clamp(bins, 2, kMaxGofBins)) {
  // Cell c covers [lo_c, lo_c + 1/512) with lo_c = -6 + c/512; it goes to the
  // equiprobable bin of its centre, so bin edges fall on the grid.
  for (int c = 0; c < kCells; ++c) {
    const double centre = -kHalfRange + (c + 0.5) / kCellsPerSigma;
    const int j = std::min(bins_ - 1, static_cast<int>(NormalCdf(centre) * bins_));
    table_[static_cast<size_t>(c)] = static_cast<uint8_t>(j);
  }
  // Exact probabilities of the bins as built: the outermost cells extend to +-inf.
  p_.fill(0.0);
  double cdf_lo = 0.0;
  for (int c = 0; c < kCells; ++c) {
    const double hi_edge = -kHalfRange + (c + 1) / kCellsPerSigma;
    const double cdf_hi = (c == kCells - 1) ? 1.0 : NormalCdf(hi_edge);
    p_[table_[static_cast<size_t>(c)]] += cdf_hi - cdf_lo;
    cdf_lo = cdf_hi;
  }
}

NormalBinning::Statistics NormalBinning::Evaluate(std::span<const uint32_t> counts) const {
  Statistics s;
  double n = 0.0;
  for (int j = 0; j < bins_; ++j) n += counts[static_cast<size_t>(j)];
  if (n <= 0.0) return s;
  double cum = 0.0;  // Z_j = sum_{i<=j} (o_i - n p_i)
  for (int j = 0; j < bins_; ++j) {
    const double e = n * p_[static_cast<size_t>(j)];
    const double d = counts[static_cast<size_t>(j)] - e;
    s.chi2 += d * d / e;
    cum += d;
    s.omega2 += cum * cum * p_[static_cast<size_t>(j)];
  }
  s.omega2 /= n;
  return s;
}

}  // namespace sinsid::sensor
