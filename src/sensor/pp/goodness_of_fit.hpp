#pragma once
// PP §3.4 windowed goodness-of-fit test (chi^2 / omega^2) of the normalized
// residuals, PP eq. (3.7) combined threshold.
#include <cmath>
#include <span>

#include "sensor/pp/fault_log.hpp"
#include "sensor/pp/predictor.hpp"
#include "sensor/pp/quantum.hpp"
#include "sinsid/sensor/statistics.hpp"

namespace sinsid::sensor::pp {

struct GofParams {
  bool enabled = false;
  NormalBinning binning;
  double chi2_thr = 0.0, omega2_thr = 0.0;
  uint32_t window = 0;  // gof.window_samples
};
GofParams MakeGofParams(const PrimaryProcessingConfig& c);

struct GofState {
  alignas(16) A6<int64_t> start_index{};
  alignas(16) A6<TimeNs> start_t_ns{};
  alignas(16) A6<uint32_t> n{};
  A6<std::array<uint32_t, kMaxGofBins>> counts{};
  // Fast path (PP §9).
  int64_t countdown = 0;     // fast-path samples before some channel completes a window
  bool window_start = true;  // some channel starts a window on its next accepted sample
};

/// Bookkeeping of the fast path after a slow-path sample.
void UpdateSchedule(GofState& s, const GofParams& gp);

/// Accepted, warm sample of channel c with normalized residual z: counted in
/// its bin; a complete window is tested and a rejection logged.
SINSID_PP_INLINE void Accumulate(GofState& s, const GofParams& gp, const QuantumState& qs, const QuantumParams& qp,
                                 const PredictorState& pred, FaultLog& log, int c, double z, TimeNs t_ns,
                                 int64_t index) {
  const auto cu = static_cast<size_t>(c);
  if (s.n[cu] == 0) { s.start_index[cu] = index; s.start_t_ns[cu] = t_ns; }
  ++s.counts[cu][static_cast<size_t>(gp.binning.Bin(z))];
  if (++s.n[cu] == gp.window) {
    const auto st = gp.binning.Evaluate(std::span<const uint32_t>(s.counts[cu].data(), kMaxGofBins));
    const double r_chi2 = st.chi2 / gp.chi2_thr, r_omega2 = st.omega2 / gp.omega2_thr;
    // A residual scale below one quantum: z takes a few discrete values and
    // a Gaussian goodness of fit says nothing about the sensor (PP §5.6).
    const double q_u = RateQuantum(qs, qp, cu);
    const bool quantization_dominated = std::isfinite(q_u) && q_u * q_u > pred.var[cu];
    if ((r_chi2 > 1.0 || r_omega2 > 1.0) && !quantization_dominated) {
      FaultEvent ev;
      ev.t_ns = s.start_t_ns[cu];
      ev.sample_index = s.start_index[cu];
      ev.duration_samples = index - s.start_index[cu] + 1;
      ev.channel = static_cast<uint8_t>(c);
      ev.type = FaultType::kGoodnessOfFit;
      ev.action = FaultAction::kFlagged;
      ev.statistic = r_chi2 >= r_omega2 ? st.chi2 : st.omega2;
      ev.threshold = r_chi2 >= r_omega2 ? gp.chi2_thr : gp.omega2_thr;
      log.Log(ev);
      log.counts.samples[static_cast<size_t>(FaultType::kGoodnessOfFit)] += ev.duration_samples;
    }
    s.n[cu] = 0;
    s.counts[cu].fill(0);
  }
}

/// Fast path (PP §9): every channel's z counted; no window completes (countdown > 0).
SINSID_PP_INLINE void FastAccumulate(GofState& s, const GofParams& gp, const Array6d& z, TimeNs t_ns, int64_t index) {
  // Cell of the 1/512-sigma grid (NormalBinning::Cell, branch-free clamp), then its bin (PP §3.4).
  const Array6d cell = ((z + NormalBinning::kHalfRange) * NormalBinning::kCellsPerSigma)
                           .max(0.0)
                           .min(static_cast<double>(NormalBinning::kCells - 1));
  if (s.window_start) {  // a window starts on some channel
    for (size_t c = 0; c < kNumChannels; ++c) {
      if (s.n[c] == 0) {
        s.start_index[c] = index;
        s.start_t_ns[c] = t_ns;
      }
    }
    s.window_start = false;
  }
  for (size_t c = 0; c < kNumChannels; ++c) {
    ++s.counts[c][static_cast<size_t>(gp.binning.BinOfCell(static_cast<int>(cell[static_cast<Eigen::Index>(c)])))];
    ++s.n[c];
  }
  --s.countdown;
}

}  // namespace sinsid::sensor::pp
