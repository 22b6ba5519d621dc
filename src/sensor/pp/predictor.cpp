// PP §3.1 local predictor and PP §3.2 robust noise scale: parameters.
#include "sensor/pp/predictor.hpp"

#include "sinsid/core/conventions.hpp"
#include "sinsid/sensor/statistics.hpp"

namespace sinsid::sensor::pp {
namespace {

/// E[min(z^2, c^2)] for z ~ N(0,1): consistency factor of the clipped variance (PP eq. 3.4).
double ClippedSecondMoment(double c) {
  const double tail = 2.0 * (1.0 - NormalCdf(c));               // P(|z| > c)
  const double phi_c = std::exp(-0.5 * c * c) / std::sqrt(2.0 * kPi);
  return (1.0 - tail - 2.0 * c * phi_c) + c * c * tail;
}

}  // namespace

PredictorParams MakePredictorParams(const PrimaryProcessingConfig& c, double raw_rate_hz) {
  PredictorParams p;
  p.trend = c.predictor.model == PredictorModel::kLocalTrend;
  p.alpha = c.predictor.alpha;
  p.beta = c.predictor.beta;
  p.slope_decay = c.predictor.slope_decay_during_fault;
  p.warmup = c.predictor.warmup_samples;
  p.lambda = std::min(1.0, 1.0 / (c.predictor.noise_scale_time_constant_s * raw_rate_hz));
  const double clip = c.predictor.noise_scale_clip_sigma;
  p.clip2 = clip * clip;
  p.inv_kappa = 1.0 / ClippedSecondMoment(clip);
  for (size_t ch = 0; ch < kNumChannels; ++ch) {
    const double floor = ch < 3 ? c.predictor.gyro_noise_floor_radps : c.predictor.accel_noise_floor_mps2;
    p.var_floor[ch] = floor * floor;
  }
  // Fast path (PP §9): the first sample count at which the noise-scale EWMA
  // weight is lambda (n lambda >= 1, the exact test of Accept) and the
  // tests are on.
  const double n_est = 1.0 / p.lambda;
  int64_t n_ewma = kNever;  // absurd time constants: slow path only
  if (n_est < 1e15) {
    n_ewma = std::max<int64_t>(1, static_cast<int64_t>(n_est) - 2);
    while (static_cast<double>(n_ewma) * p.lambda < 1.0) ++n_ewma;
  }
  p.fast_min_accepted = std::max<int64_t>(n_ewma, c.predictor.warmup_samples);
  return p;
}

}  // namespace sinsid::sensor::pp
