#pragma once
// PP §4 recurrent smoothing (optional): exponential (order 1) / Brown's
// double exponential (order 2), or the steady-state Kalman filter of the
// local level (order 1) / local linear trend (order 2).
#include "sensor/pp/common.hpp"

namespace sinsid::sensor::pp {

struct SmoothingParams {
  SmootherStructure structure = SmootherStructure::kExponential;
  int order = 1;
  double k1 = 0.0, k2 = 0.0;  // steady-state gains
};
SmoothingParams MakeSmoothingParams(const PrimaryProcessingConfig::Smoothing& sm);

struct SmootherState {
  alignas(16) A6<double> s1{}, s2{};  // smoother states
  A6<bool> init{};
  bool ready = false;  // every smoother initialized
};

/// Smooths the six channels x into out.
void SmoothAll(SmootherState& s, const SmoothingParams& sp, const double* x, double* out);

}  // namespace sinsid::sensor::pp
