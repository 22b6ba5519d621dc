#pragma once
// PP §3.1 local predictor (alpha-beta filter, per channel, O(1)) and PP §3.2
// robust noise scale (clipped EWMA of the squared residuals).
#include <algorithm>
#include <cmath>

#include "sensor/pp/common.hpp"

namespace sinsid::sensor::pp {

struct PredictorParams {
  bool trend = true;                // local trend (slope) or local level
  double alpha = 0.0, beta = 0.0;   // level and slope gains
  double slope_decay = 0.0;         // slope factor per sample while the predictor coasts
  int64_t warmup = 0;               // predictor.warmup_samples
  double lambda = 0.0;              // EWMA weight of the noise scale
  double clip2 = 9.0;               // clip^2
  double inv_kappa = 1.0;           // Gaussian consistency of the clipped variance
  alignas(16) A6<double> var_floor{};  // noise floor^2 (raised by the quantum, PP §5.6)
  // Fast path (PP §9): warm and past the running-mean start of the noise scale.
  int64_t fast_min_accepted = 0;
};
PredictorParams MakePredictorParams(const PrimaryProcessingConfig& c, double raw_rate_hz);

struct PredictorState {
  alignas(16) A6<double> level{}, slope{};    // PP eq. (3.1)
  alignas(16) A6<double> var{}, inv_scale{};  // robust residual variance and 1/scale (PP eq. 3.2)
  alignas(16) A6<double> var_floor{};         // max(noise floor^2, (quantum in rate units)^2 / 12)
  alignas(16) A6<int64_t> n_accepted{};       // counted until the fast path takes over (only compared with thresholds below that)
  alignas(16) A6<double> last_good{};
  A6<bool> init{};
};

/// First finite sample of channel c: the predictor starts at it.
SINSID_PP_INLINE void Start(PredictorState& s, const PredictorParams& pp, size_t c, double u) {
  s.level[c] = u;
  s.slope[c] = 0.0;
  s.last_good[c] = u;
  s.var_floor[c] = pp.var_floor[c];
  s.n_accepted[c] = 1;
}

/// Level restart at u (after a time gap, or a large step).
SINSID_PP_INLINE void Restart(PredictorState& s, size_t c, double u) {
  s.level[c] = u;
  s.slope[c] = 0.0;
}

/// One-step prediction, PP eq. (3.1); the slope stays 0 for the local level.
SINSID_PP_INLINE double Predict(const PredictorState& s, size_t c) { return s.level[c] + s.slope[c]; }

/// During a fault the predictor coasts from its prediction p (PP §5).
SINSID_PP_INLINE void Coast(PredictorState& s, const PredictorParams& pp, size_t c, double p) {
  s.level[c] = p;
  s.slope[c] *= pp.slope_decay;
}

/// Accepted sample u with residual e = u - p: predictor (PP eq. 3.1) and
/// robust scale (PP eq. 3.2, 3.4).
SINSID_PP_INLINE void Accept(PredictorState& s, const PredictorParams& pp, size_t c, double p, double e, double u,
                             bool warm) {
  s.level[c] = p + pp.alpha * e;
  if (pp.trend) s.slope[c] += pp.beta * e;
  // Running mean during the first 1/lambda samples, then the EWMA (no division once warm).
  const double lam = static_cast<double>(s.n_accepted[c]) * pp.lambda >= 1.0
                         ? pp.lambda
                         : 1.0 / static_cast<double>(s.n_accepted[c]);
  double e2 = e * e;
  if (warm) e2 = std::min(e2, pp.clip2 * s.var[c]) * pp.inv_kappa;
  s.var[c] += lam * (e2 - s.var[c]);
  s.inv_scale[c] = 1.0 / std::sqrt(std::max(s.var[c], s.var_floor[c]));
  ++s.n_accepted[c];
  s.last_good[c] = u;
}

/// The accepted-sample update of all channels at once (fast path, PP §9):
/// the operations of Accept() in the same order, past the running-mean start
/// (lambda) and warm (clipped). n_accepted is not counted: it is compared only
/// with thresholds <= fast_min_accepted, which every channel has passed.
SINSID_PP_INLINE void AcceptAll(PredictorState& s, const PredictorParams& pp, const Array6d& p, const Array6d& e,
                                const CMap6& u) {
  Map6 level(s.level.data()), slope(s.slope.data()), var(s.var.data()), inv_scale(s.inv_scale.data());
  const Array6d e2 = (e * e).min(pp.clip2 * var) * pp.inv_kappa;
  level = p + pp.alpha * e;
  if (pp.trend) slope += pp.beta * e;
  var += pp.lambda * (e2 - var);
  inv_scale = var.max(CMap6(s.var_floor.data())).sqrt().inverse();
  Map6(s.last_good.data()) = u;
}

}  // namespace sinsid::sensor::pp
