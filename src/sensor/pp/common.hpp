#pragma once
// Shared definitions of the primary-processing stages (src/sensor/pp/, one
// file per stage; equations in docs/primary-processing.md, cited as PP §n).
// The stage headers are included only by src/sensor/primary_processing.cpp,
// so that their hot-path functions are inlined into Push(), which is
// compiled twice (SINSID_PP_HOT_CLONES, PP §9); the rarely needed functions
// are out of line in the stage's .cpp file.
#include <array>
#include <cstdint>
#include <limits>

#include <Eigen/Dense>

#include "sinsid/sensor/primary_processing.hpp"

// A stage function on the per-sample path: always inlined into its caller
// (FilterChannel, FilterFast or Push), so that it is part of both clones of Push().
#define SINSID_PP_INLINE __attribute__((always_inline)) inline

namespace sinsid::sensor::pp {

/// Per-channel state as a struct of arrays (PP §9).
template <class T>
using A6 = std::array<T, kNumChannels>;

inline constexpr double kInf = std::numeric_limits<double>::infinity();
inline constexpr int64_t kNever = std::numeric_limits<int64_t>::max();

// The six channels together: three SSE2 packets per operation (PP §9).
using Array6d = Eigen::Array<double, kNumChannels, 1>;
using Map6 = Eigen::Map<Array6d, Eigen::Aligned16>;
using CMap6 = Eigen::Map<const Array6d, Eigen::Aligned16>;
using Map6U = Eigen::Map<Array6d>;  // the diagnostic arrays need not be 16-byte aligned

/// Gyro and accelerometer of one axis side by side (one SSE2 packet, PP §9).
using Lanes = Eigen::Array2d;

}  // namespace sinsid::sensor::pp
