#pragma once
// Distributions and goodness-of-fit statistics used by the robust digital
// filter of the primary processing (docs/primary-processing.md §3, §4).
// Quantile functions are evaluated at construction of a filter, never per
// sample; NormalBinning::Bin() is the only per-sample function here.
#include <array>
#include <cstdint>
#include <span>

namespace sinsid::sensor {

/// Standard normal CDF Phi(z).
double NormalCdf(double z);
/// z such that 1 - Phi(z) = p_upper, p_upper in (0, 1).
double NormalUpperQuantile(double p_upper);

/// Regularized upper incomplete gamma Q(a, x) = Gamma(a, x) / Gamma(a), a > 0, x >= 0.
double RegularizedGammaQ(double a, double x);
/// P(chi2_dof > x).
double ChiSquareUpperTail(double x, double dof);
/// x such that P(chi2_dof > x) = p_upper (bisection on ChiSquareUpperTail).
double ChiSquareUpperQuantile(double p_upper, double dof);

/// Regularized incomplete beta I_x(a, b), a, b > 0, x in [0, 1] (continued
/// fraction, Lentz; the symmetry I_x(a, b) = 1 - I_{1-x}(b, a) where it converges slowly).
double RegularizedBeta(double a, double b, double x);
/// P(T^2 > x) for Student's t with `dof` degrees of freedom, i.e. the upper
/// tail of F(1, dof): I_{dof/(dof+x)}(dof/2, 1/2).
double StudentTSquaredUpperTail(double x, double dof);
/// x such that P(T^2 > x) = p_upper (bisection); -> chi2_1 quantile as dof -> inf.
double StudentTSquaredUpperQuantile(double p_upper, double dof);

/// Asymptotic (n -> inf) CDF of the Cramer-von Mises omega^2 statistic for a
/// fully specified continuous null (Csorgo & Faraway 1996, eq. 1.2):
///   V(x) = sum_k Gamma(k+1/2)/(Gamma(k+1) pi^(3/2) sqrt(x)) sqrt(4k+1)
///          exp(-q_k) K_{1/4}(q_k),   q_k = (4k+1)^2 / (16 x).
double CramerVonMisesAsymptoticCdf(double omega2);
/// x such that 1 - V(x) = p_upper; p_upper in [1e-9, 0.5].
double CramerVonMisesUpperQuantile(double p_upper);

/// Exact Cramer-von Mises statistic of a sample against N(0, 1):
///   omega^2 = 1/(12 n) + sum_i (Phi(z_(i)) - (2i - 1)/(2n))^2  (sorted z).
/// Sorts a copy (allocates): diagnostic and test use only, not per sample.
double CramerVonMisesNormal(std::span<const double> z);

inline constexpr int kMaxGofBins = 64;

/// Grouping of normalized residuals into `bins` cells that are equiprobable
/// under N(0, 1) up to the lookup grid (cell edges on a 1/512-sigma grid over
/// [-6, 6], 6 KiB table); the exact probabilities of the cells as built are kept, so the
/// expected counts are exact. Bin() is O(1): one multiply and a table lookup.
class NormalBinning {
 public:
  NormalBinning() : NormalBinning(32) {}
  explicit NormalBinning(int bins);
  [[nodiscard]] int bins() const { return bins_; }
  [[nodiscard]] double probability(int j) const { return p_[static_cast<size_t>(j)]; }
  [[nodiscard]] int Bin(double z) const { return BinOfCell(Cell(z)); }
  /// Grid cell of z: floor((z + 6) 512) clamped to [0, kCells - 1] (NaN: 0).
  /// Branch-free; the clamp also covers z just below 6, where z + 6 rounds to 12.
  [[nodiscard]] static int Cell(double z) {
    double c = (z + kHalfRange) * kCellsPerSigma;
    c = c > 0.0 ? c : 0.0;
    c = c < kCells - 1.0 ? c : kCells - 1.0;
    return static_cast<int>(c);
  }
  /// Bin of grid cell `cell` in [0, kCells).
  [[nodiscard]] int BinOfCell(int cell) const { return table_[static_cast<size_t>(cell)]; }
  struct Statistics {
    double chi2 = 0.0;    ///< Pearson X^2 = sum (o_j - n p_j)^2 / (n p_j), dof = bins - 1
    double omega2 = 0.0;  ///< grouped Cramer-von Mises W^2 = (1/n) sum_j Z_j^2 p_j, Z_j = sum_{i<=j}(o_i - n p_i)
  };
  /// Statistics of the counts of one window of n = sum(counts) residuals.
  [[nodiscard]] Statistics Evaluate(std::span<const uint32_t> counts) const;

  static constexpr double kHalfRange = 6.0;      ///< grid covers [-6, 6) sigma
  static constexpr double kCellsPerSigma = 512.0;
  static constexpr int kCells = 6144;

 private:
  int bins_ = 32;
  std::array<uint8_t, kCells> table_{};
  std::array<double, kMaxGofBins> p_{};
};

}  // namespace sinsid::sensor
