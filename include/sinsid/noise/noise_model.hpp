#pragma once
// Stochastic error models of one sensor axis and their fits to the Allan
// variance (weighted least squares in log AVAR, Ceres) and to the sample
// autocovariance. Derivations and unit conversions: docs/noise.md sec. 2-3.
//
// Signal unit u: rad/s for a gyro, m/s^2 for an accelerometer (SI inside).
// AVAR of each term at tau = m * tau0 for data sampled at tau0 (exact for the
// sampled process where a closed form exists, IEEE Std 952-1997 Annex C otherwise):
//   quantization       Q (u*s)        3 Q^2 / tau^2
//   white (ARW / VRW)  N (u*sqrt(s))  N^2 / tau            (PSD of the rate noise N^2, u^2*s)
//   bias instability   B (u)          (2 ln 2 / pi) B^2    (flat approximation)
//   rate random walk   K (u/sqrt(s))  K^2 tau0 (2 m^2 + 1) / (6 m)   (-> K^2 tau / 3)
//   rate ramp          R (u/s)        R^2 tau^2 / 2
//   Gauss-Markov       sigma (u), tau_c (s): paper Eq. (9)-(10), dx/dt = -x/tau_c + sigma sqrt(2/tau_c) xi,
//     sampled: AR(1) with phi = exp(-tau0/tau_c), stationary variance sigma^2:
//     AVAR(m) = sigma^2 / m^2 * [ m + 2 phi (m (1-phi) - (1-phi^m)) / (1-phi)^2 - phi (1-phi^m)^2 / (1-phi)^2 ]
//     (-> white with N^2 = 2 sigma^2 tau_c for tau >> tau_c; RRW with K^2 = 2 sigma^2 / tau_c for tau << tau_c).
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/core/status.hpp"
#include "sinsid/noise/allan.hpp"

namespace sinsid::noise {

enum class SensorKind { kGyro, kAccel };
const char* ToString(SensorKind k);  ///< "gyro" / "accel"

enum class TermKind { kQuantization, kWhite, kBiasInstability, kRateRandomWalk, kRateRamp, kGaussMarkov };
const char* ToString(TermKind k);

struct NoiseTerm {
  TermKind kind = TermKind::kWhite;
  double value = 0.0;     ///< Q, N, B, K, R or GM sigma (SI, see header)
  double value_sd = 0.0;  ///< 1-sigma fit uncertainty of value (0: not available)
  double tau_s = 0.0;     ///< GM correlation time tau_c (GM only)
  double tau_sd_s = 0.0;  ///< 1-sigma of tau_c
  bool at_bound = false;  ///< the fit ended on a bound (term negligible or unresolved)
};

struct NoiseModel {
  std::vector<NoiseTerm> terms;
  /// Model AVAR (u^2) at averaging factor m for sampling interval tau0_s.
  [[nodiscard]] double Avar(double m, double tau0_s) const;
  /// AVAR of one term.
  static double TermAvar(const NoiseTerm& t, double m, double tau0_s);
  /// Autocovariance at lag (s) of the GM terms (white contributes only at lag 0).
  [[nodiscard]] double GaussMarkovAutocovariance(double lag_s) const;
  /// GM terms sorted by tau (slowest last).
  [[nodiscard]] std::vector<NoiseTerm> GaussMarkovTerms() const;
  [[nodiscard]] const NoiseTerm* Find(TermKind k) const;
};

struct AllanFitOptions {
  bool quantization = false;
  bool white = true;
  bool bias_instability = false;
  bool rate_random_walk = false;
  bool rate_ramp = false;
  int n_gauss_markov = 0;   ///< number of first-order GM terms (0..4)
  /// Huber loss on the normalised log residuals (robust to single bad points).
  bool huber = false;
  double huber_delta = 1.5;
  /// Refit after recomputing the EDF weights from the fitted model's slope.
  int edf_refinements = 1;
  /// GM correlation-time bounds (s); <= 0: tau0/4 and 4 * the largest cluster time.
  double gm_tau_min_s = 0.0;
  double gm_tau_max_s = 0.0;
  [[nodiscard]] bool IsValid(std::string* why) const;
  /// The IEEE Std 952 set: Q, N, B, K, R.
  static AllanFitOptions Ieee() {
    AllanFitOptions o;
    o.quantization = o.bias_instability = o.rate_random_walk = o.rate_ramp = true;
    return o;
  }
  /// White noise plus n first-order GM terms (the filter's model).
  static AllanFitOptions GaussMarkov(int n, bool with_white = true) {
    AllanFitOptions o;
    o.white = with_white;
    o.n_gauss_markov = n;
    return o;
  }
};

struct FitSummary {
  bool converged = false;
  std::string message;       ///< Ceres termination message of the best start
  double cost = 0.0;         ///< 0.5 * sum of squared (weighted) residuals
  double chi2_per_dof = 0.0; ///< sum r^2 / (points - parameters); ~1 for an adequate model
  int n_points = 0;
  int n_parameters = 0;
  int n_starts = 0;          ///< multi-start count (GM correlation times)
};

struct AllanFit {
  NoiseModel model;
  FitSummary summary;
  std::vector<double> model_avar;   ///< model AVAR at each curve point
  std::vector<double> model_slope;  ///< model log-log AVAR slope at each point (for EDF)
};

/// Weighted least squares of log AVAR: r_i = (ln AVAR_model - ln AVAR_i) * sqrt(edf_i / 2)
/// (Var ln(chi2_nu / nu) ~ 2 / nu). Coefficients are fitted as logarithms of
/// their squares (positivity); GM terms by multi-start over tau_c. The 1-sigma
/// uncertainties come from (J^T J)^-1 scaled by max(1, chi2/dof); they ignore
/// the correlation between overlapping Allan points and are optimistic.
Expected<AllanFit> FitAllan(const AllanCurve& curve, const AllanFitOptions& opt);

/// Sample autocovariance of the mean-removed signal at log-spaced lags.
struct Autocovariance {
  double rate_hz = 0.0;
  size_t n_samples = 0;
  double variance = 0.0;       ///< lag 0 (u^2)
  std::vector<size_t> lag;     ///< in samples (>= 1)
  std::vector<double> lag_s;
  std::vector<double> value;   ///< biased estimator (1/N) sum (y_k - ybar)(y_{k+l} - ybar), u^2
};
/// Lags 1..max_lag (max_lag <= n/2), `points_per_octave` per octave. Cost O(n * lags).
Expected<Autocovariance> ComputeAutocovariance(const double* y, size_t n, double rate_hz, size_t max_lag,
                                               int points_per_octave = 8);

struct AcfFitOptions {
  int n_gauss_markov = 1;
  bool huber = false;
  double huber_delta = 1.5;
  /// Free constant c added to the model (absorbs the mean-removal bias and
  /// slower processes): R(l) = sum sigma_i^2 exp(-l tau0 / tau_i) + c.
  bool constant_offset = true;
};
struct AcfFit {
  NoiseModel model;        ///< GM terms only; value_sd / tau_sd_s NaN where unavailable
  double offset = 0.0;     ///< c (u^2)
  double offset_sd = std::numeric_limits<double>::quiet_NaN();  ///< 1-sigma of c (u^2); NaN without an offset
  FitSummary summary;      ///< chi2_per_dof uses the uniform SE R(0)/sqrt(n): a shape measure, not a test statistic
  std::vector<double> model_value;
  std::vector<std::string> notes;  ///< how the sigmas were obtained and where they are unavailable or approximate
};
/// Least squares of R(l) with uniform weights (SE ~ R(0)/sqrt(n)); `init` (GM
/// terms, may be null) seeds the correlation times, else multi-start.
/// Parameter sigmas: sandwich covariance with the Bartlett (1946) covariance
/// of the sample autocovariances at the fitted model (the lags are strongly
/// correlated); NaN for a parameter on a bound or not determined by the lags
/// (docs/noise.md sec. 2).
Expected<AcfFit> FitAutocovariance(const Autocovariance& acf, const AcfFitOptions& opt, const NoiseModel* init);

/// MAD outlier screen: samples with |y - median| > k * 1.4826 * MAD are
/// replaced by linear interpolation between the nearest good neighbours.
struct OutlierReport {
  size_t n_replaced = 0;
  double median = 0.0;
  double robust_sigma = 0.0;  ///< 1.4826 * MAD
  double threshold = 0.0;     ///< k * robust_sigma
};
OutlierReport ReplaceOutliersMad(std::vector<double>* y, double k_sigma);

// ---------------------------------------------------------------------------
// Units at the edge. Every term in filter (SI) and datasheet units, with the
// conversion written out; priors for `sinsid identify`.

/// JSON of a model: per term its SI value, datasheet value, units, uncertainty
/// and the conversion formula (docs/noise.md sec. 3).
nlohmann::json NoiseModelToJson(const NoiseModel& m, SensorKind kind, double rate_hz);

struct Prior {
  std::string name;   ///< SENSOR.AXIS.QUANTITY, e.g. gyro.x.drift_tau_s
  std::string unit;
  double value = 0.0;
  double sigma = 0.0; ///< 1-sigma fit uncertainty (same unit)
  std::string source = "allan";
};
/// Priors of one axis: GM drift (slowest GM term of `gm_model`) sigma in SI and
/// datasheet units and tau; white noise as PSD and datasheet; from `ieee_model`
/// (may be null) bias instability, rate random walk, quantization.
std::vector<Prior> MakePriors(SensorKind kind, const std::string& axis, const NoiseModel& gm_model,
                              const NoiseModel* ieee_model);
nlohmann::json PriorsToJson(const std::vector<Prior>& priors);

}  // namespace sinsid::noise
