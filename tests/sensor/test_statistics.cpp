// Distributions and goodness-of-fit statistics against known values and
// against Monte-Carlo samples of known distributions.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "sinsid/sensor/statistics.hpp"

namespace sinsid::sensor {
namespace {

TEST(Statistics, ChiSquareQuantilesMatchTables) {
  // Tabulated values (Abramowitz & Stegun 26.4; exact for dof 2: -2 ln p).
  EXPECT_NEAR(ChiSquareUpperQuantile(1e-6, 1.0), 23.9281, 1e-3);
  EXPECT_NEAR(ChiSquareUpperQuantile(0.05, 1.0), 3.841459, 1e-5);
  EXPECT_NEAR(ChiSquareUpperQuantile(0.01, 2.0), -2.0 * std::log(0.01), 1e-9);
  EXPECT_NEAR(ChiSquareUpperQuantile(0.05, 31.0), 44.98534, 1e-3);
  EXPECT_NEAR(ChiSquareUpperQuantile(0.001, 10.0), 29.5883, 1e-3);
  for (double x : {0.01, 0.5, 3.0, 30.0, 80.0}) {
    EXPECT_NEAR(ChiSquareUpperTail(x, 2.0), std::exp(-0.5 * x), 1e-14 + 1e-12 * std::exp(-0.5 * x));
    EXPECT_NEAR(ChiSquareUpperTail(x, 1.0), std::erfc(std::sqrt(0.5 * x)), 1e-14 + 1e-10 * std::erfc(std::sqrt(0.5 * x)));
  }
}

TEST(Statistics, StudentTQuantilesMatchTables) {
  // Two-sided t quantiles (tables of Student's t; t^2 is F(1, dof)).
  EXPECT_NEAR(std::sqrt(StudentTSquaredUpperQuantile(0.05, 10.0)), 2.228139, 1e-5);
  EXPECT_NEAR(std::sqrt(StudentTSquaredUpperQuantile(0.01, 30.0)), 2.749996, 1e-5);
  EXPECT_NEAR(std::sqrt(StudentTSquaredUpperQuantile(0.001, 60.0)), 3.460200, 1e-5);
  EXPECT_NEAR(std::sqrt(StudentTSquaredUpperQuantile(0.1, 1.0)), 6.313752, 1e-5);  // Cauchy: tan(0.45 pi)
  // dof 1 (Cauchy) and dof 2 in closed form; dof -> inf: chi2_1.
  for (double t : {0.1, 1.0, 4.0, 30.0}) {
    EXPECT_NEAR(StudentTSquaredUpperTail(t * t, 1.0), 1.0 - 2.0 / M_PI * std::atan(t), 1e-13);
    EXPECT_NEAR(StudentTSquaredUpperTail(t * t, 2.0), 1.0 - t / std::sqrt(2.0 + t * t), 1e-13);
  }
  EXPECT_NEAR(StudentTSquaredUpperQuantile(1e-6, 1e7), ChiSquareUpperQuantile(1e-6, 1.0), 1e-4);
  // Regularized beta: I_x(1, 1) = x, I_x(a, 1) = x^a, symmetry.
  EXPECT_NEAR(RegularizedBeta(1.0, 1.0, 0.3), 0.3, 1e-14);
  EXPECT_NEAR(RegularizedBeta(2.5, 1.0, 0.7), std::pow(0.7, 2.5), 1e-14);
  EXPECT_NEAR(RegularizedBeta(3.0, 5.0, 0.4) + RegularizedBeta(5.0, 3.0, 0.6), 1.0, 1e-14);
}

TEST(Statistics, NormalQuantile) {
  EXPECT_NEAR(NormalUpperQuantile(0.025), 1.959964, 1e-6);
  EXPECT_NEAR(NormalUpperQuantile(0.5), 0.0, 1e-12);
  EXPECT_NEAR(NormalCdf(NormalUpperQuantile(1e-6)), 1.0 - 1e-6, 1e-12);
}

TEST(Statistics, CramerVonMisesAsymptoticQuantilesMatchTables) {
  // Anderson & Darling (1952) table of the limiting distribution.
  EXPECT_NEAR(CramerVonMisesUpperQuantile(0.10), 0.34730, 1e-3);
  EXPECT_NEAR(CramerVonMisesUpperQuantile(0.05), 0.46136, 1e-3);
  EXPECT_NEAR(CramerVonMisesUpperQuantile(0.01), 0.74346, 1e-3);
  EXPECT_NEAR(CramerVonMisesUpperQuantile(0.001), 1.16786, 2e-3);
  // Mean of the limit law is 1/6: integral of (1 - V).
  double mean = 0.0;
  const double h = 1e-3;
  for (double x = 0.5 * h; x < 6.0; x += h) mean += (1.0 - CramerVonMisesAsymptoticCdf(x)) * h;
  EXPECT_NEAR(mean, 1.0 / 6.0, 2e-3);
}

TEST(Statistics, CramerVonMisesExactStatisticRejectsAtNominalRate) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  const double q05 = CramerVonMisesUpperQuantile(0.05);
  int reject_null = 0, reject_shift = 0;
  const int trials = 3000, n = 200;
  std::vector<double> z(n), zs(n);
  for (int t = 0; t < trials; ++t) {
    for (int i = 0; i < n; ++i) {
      z[i] = g(rng);
      zs[i] = z[i] + 0.3;
    }
    reject_null += CramerVonMisesNormal(z) > q05;
    reject_shift += CramerVonMisesNormal(zs) > q05;
  }
  EXPECT_NEAR(reject_null / double(trials), 0.05, 0.012);
  EXPECT_GT(reject_shift / double(trials), 0.8);
}

TEST(Statistics, NormalBinningCellIsClampedAndMonotone) {
  // z just below 6 makes z + 6 round to 12 (cell 6144, one past the table):
  // the branch-free cell index clamps it to the last cell.
  const double below6 = std::nextafter(6.0, 0.0);
  EXPECT_EQ((below6 + NormalBinning::kHalfRange) * NormalBinning::kCellsPerSigma, 6144.0);
  EXPECT_EQ(NormalBinning::Cell(below6), NormalBinning::kCells - 1);
  EXPECT_EQ(NormalBinning::Cell(-6.0), 0);
  EXPECT_EQ(NormalBinning::Cell(-1e300), 0);
  EXPECT_EQ(NormalBinning::Cell(std::numeric_limits<double>::infinity()), NormalBinning::kCells - 1);
  EXPECT_EQ(NormalBinning::Cell(std::nan("")), 0);
  const NormalBinning b(32);
  EXPECT_EQ(b.Bin(below6), 31);
  // Cells and bins are non-decreasing in z, and a cell is [lo, lo + 1/512).
  int last_cell = 0, last_bin = 0;
  for (double z = -6.5; z < 6.5; z += 1.0 / 1024.0) {
    const int c = NormalBinning::Cell(z);
    EXPECT_GE(c, last_cell);
    EXPECT_GE(b.Bin(z), last_bin);
    last_cell = c;
    last_bin = b.Bin(z);
  }
  EXPECT_EQ(NormalBinning::Cell(-6.0 + 3.0 / 512.0), 3);
  EXPECT_EQ(NormalBinning::Cell(-6.0 + 3.0 / 512.0 - 1e-9), 2);
}

TEST(Statistics, NormalBinningIsEquiprobableAndCalibrated) {
  const NormalBinning b(32);
  double sum = 0.0;
  for (int j = 0; j < b.bins(); ++j) {
    sum += b.probability(j);
    EXPECT_NEAR(b.probability(j), 1.0 / 32.0, 0.03 / 32.0) << j;
  }
  EXPECT_NEAR(sum, 1.0, 1e-12);
  EXPECT_EQ(b.Bin(-100.0), 0);
  EXPECT_EQ(b.Bin(100.0), 31);
  EXPECT_EQ(b.Bin(std::nan("")), 0);

  // Monte Carlo under N(0,1): X^2 ~ chi2(31), grouped W^2 close to the exact one.
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g(0.0, 1.0);
  const double chi2_q = ChiSquareUpperQuantile(0.05, 31.0), w2_q = CramerVonMisesUpperQuantile(0.05);
  const int trials = 2000, n = 1000;
  int rej_chi2 = 0, rej_w2 = 0;
  double mean_chi2 = 0.0, mean_diff = 0.0;
  std::vector<double> z(n);
  for (int t = 0; t < trials; ++t) {
    std::array<uint32_t, kMaxGofBins> counts{};
    for (int i = 0; i < n; ++i) {
      z[i] = g(rng);
      ++counts[static_cast<size_t>(b.Bin(z[i]))];
    }
    const auto st = b.Evaluate(counts);
    mean_chi2 += st.chi2 / trials;
    rej_chi2 += st.chi2 > chi2_q;
    rej_w2 += st.omega2 > w2_q;
    mean_diff += std::fabs(st.omega2 - CramerVonMisesNormal(z)) / trials;
  }
  EXPECT_NEAR(mean_chi2, 31.0, 0.6);
  EXPECT_NEAR(rej_chi2 / double(trials), 0.05, 0.015);
  // Grouping can only lower the power slightly; the size stays at or below nominal.
  EXPECT_LT(rej_w2 / double(trials), 0.065);
  EXPECT_GT(rej_w2 / double(trials), 0.03);
  EXPECT_LT(mean_diff, 0.01);
}

TEST(Statistics, NormalBinningDetectsWrongDistributions) {
  const NormalBinning b(32);
  std::mt19937_64 rng(3);
  std::exponential_distribution<double> e(1.0);
  std::uniform_int_distribution<int> coin(0, 1);
  std::normal_distribution<double> g(0.0, 1.0);
  const double chi2_q = ChiSquareUpperQuantile(0.005, 31.0), w2_q = CramerVonMisesUpperQuantile(0.005);
  int rej_laplace = 0, rej_wide = 0;
  for (int t = 0; t < 200; ++t) {
    std::array<uint32_t, kMaxGofBins> cl{}, cw{};
    for (int i = 0; i < 1000; ++i) {
      ++cl[static_cast<size_t>(b.Bin((coin(rng) ? 1 : -1) * e(rng) / std::sqrt(2.0)))];  // unit variance
      ++cw[static_cast<size_t>(b.Bin(1.3 * g(rng)))];
    }
    const auto sl = b.Evaluate(cl), sw = b.Evaluate(cw);
    rej_laplace += sl.chi2 > chi2_q || sl.omega2 > w2_q;
    rej_wide += sw.chi2 > chi2_q || sw.omega2 > w2_q;
  }
  EXPECT_GT(rej_laplace, 180);
  EXPECT_GT(rej_wide, 150);
}

}  // namespace
}  // namespace sinsid::sensor
