#pragma once
// PP §5.6 quantized data: the quantum of each channel, estimated from the
// steps between accepted samples, floors the residual scale at q / sqrt(12).
#include "sensor/pp/predictor.hpp"

namespace sinsid::sensor::pp {

struct QuantumParams {
  alignas(16) A6<double> u_nominal{};  // u = y * u_nominal at the nominal rate (1 for rates)
};
QuantumParams MakeQuantumParams(const ImuStreamInfo& stream);

struct QuantumState {
  alignas(16) A6<double> quantum{};   // confirmed quantum (recorded units), inf none
  alignas(16) A6<double> search{};    // steps below this are quantum candidates (quantum; 0: search over)
  alignas(16) A6<double> cand{};      // current candidate step and its consecutive confirmations
  alignas(16) A6<int32_t> cand_n{}, misses{};
  bool searching = true;              // some channel still looks for its quantum (search > 0)
};

/// First sample of channel c: no quantum, the search starts.
SINSID_PP_INLINE void StartChannel(QuantumState& s, size_t c) {
  s.quantum[c] = s.search[c] = kInf;
  s.cand[c] = 0.0;
  s.cand_n[c] = s.misses[c] = 0;
}

/// A step between accepted samples of channel c; a confirmed quantum raises
/// the channel's variance floor in `pred`.
void QuantumStep(QuantumState& s, const QuantumParams& qp, const PredictorParams& pp, PredictorState& pred, size_t c,
                 double step);

/// The quantum of channel c in rate units (inf none).
SINSID_PP_INLINE double RateQuantum(const QuantumState& s, const QuantumParams& qp, size_t c) {
  return s.quantum[c] * qp.u_nominal[c];
}

}  // namespace sinsid::sensor::pp
