#pragma once
// --truth of `replay` and `identify`: a reference trajectory from our
// simulator's truth file, or from a gnss-ins-sim output folder. Header-only;
// a target that uses it links sinsid_sim (sim::ReadTruth).
#include <algorithm>
#include <filesystem>
#include <string>

#include "sinsid/replay/reference.hpp"
#include "sinsid/sim/simulator.hpp"

namespace sinsid::replay {

/// Reference for the scores from a simulator truth already read.
inline ReferenceTrajectory ReferenceFromTruth(const sim::Truth& t) {
  ReferenceTrajectory ref;
  // Every k-th record, >= 50 Hz (the replay interpolates linearly between them).
  const size_t k = std::max<size_t>(1, static_cast<size_t>(t.rate_hz / 100.0));
  for (size_t i = 0; i < t.records.size(); i += k) {
    const auto& tr = t.records[i];
    ref.t_ns.push_back(tr.t_ns);
    ref.position.push_back({tr.lat_rad, tr.lon_rad, tr.h_m});
    ref.v_enu_mps.emplace_back(tr.v_enu_mps[0], tr.v_enu_mps[1], tr.v_enu_mps[2]);
    ref.q_n_b.emplace_back(tr.q_n_b[0], tr.q_n_b[1], tr.q_n_b[2], tr.q_n_b[3]);
  }
  return ref;
}

/// `path`: a gnss-ins-sim folder, or a simulator truth file; for the latter
/// the truth itself is kept in *truth (if not null) for the report curves,
/// so the file is read once.
inline Expected<ReferenceTrajectory> LoadReference(const std::string& path, sim::Truth* truth = nullptr) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return LoadGnssInsSimTruth(path);
  auto t = sim::ReadTruth(path);
  if (!t) return t.error();
  ReferenceTrajectory ref = ReferenceFromTruth(*t);
  if (truth != nullptr) *truth = std::move(*t);
  return ref;
}

}  // namespace sinsid::replay
