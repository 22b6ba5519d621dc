// PP §5.6 quantized data: quantum estimate.
#include "sensor/pp/quantum.hpp"

namespace sinsid::sensor::pp {

QuantumParams MakeQuantumParams(const ImuStreamInfo& stream) {
  QuantumParams q;
  const bool gyro_inc = stream.gyro_signal == io::GyroSignal::kAngleIncrement_rad;
  const bool accel_inc = stream.accel_signal == io::AccelSignal::kVelocityIncrement_mps;
  for (size_t ch = 0; ch < kNumChannels; ++ch) q.u_nominal[ch] = (ch < 3 ? gyro_inc : accel_inc) ? stream.raw_rate_hz : 1.0;
  return q;
}

// Quantum estimate of channel c (PP §5.6) from a step between accepted
// samples: a step smaller than the current quantum becomes the quantum once
// three such steps in succession are equal (to 1e-6, for quanta held as
// decimal multiples),
// so isolated odd values (a saturated sample, a time-jittered increment)
// do not count; continuous data never repeat a step and the search stops
// after kQuantumMisses candidates. Quantization noise has variance q^2 / 12
// (uniform error), so the residual scale is floored there: a one-quantum
// step of a quiet quantized channel (|z| <= sqrt(12)) is never a spike.
void QuantumStep(QuantumState& s, const QuantumParams& qp, const PredictorParams& pp, PredictorState& pred, size_t c,
                 double step) {
  constexpr int32_t kQuantumConfirmations = 3, kQuantumMisses = 4096;
  if (!(step < s.search[c])) return;
  if (std::fabs(step - s.cand[c]) <= 1e-6 * step) {
    if (++s.cand_n[c] < kQuantumConfirmations) return;
    s.quantum[c] = s.search[c] = s.cand[c];
    s.cand_n[c] = 0;
    const double q_u = RateQuantum(s, qp, c);
    pred.var_floor[c] = std::max(pp.var_floor[c], q_u * q_u / 12.0);
    return;
  }
  s.cand[c] = step;
  s.cand_n[c] = 1;
  if (++s.misses[c] > kQuantumMisses) {
    s.search[c] = 0.0;
    s.searching = false;
    for (size_t k = 0; k < kNumChannels; ++k) s.searching = s.searching || s.search[k] > 0.0;
  }
}

}  // namespace sinsid::sensor::pp
