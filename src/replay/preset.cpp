// IMU grade presets, see include/sinsid/replay/preset.hpp and docs/replay.md.
#include "sinsid/replay/preset.hpp"

namespace sinsid::replay {

const std::vector<ImuPreset>& ImuPresets() {
  // navigation: exactly the replay's and the identification's defaults.
  // tactical: 1-10 deg/h gyros, ~1 mg accelerometers (RLG/FOG/MEMS tactical).
  // mems: industrial / consumer MEMS, turn-on biases to ~0.1 deg/s and ~10 mg
  // (a phone's gyro: 0.2 deg/s before its own bias estimate).
  static const std::vector<ImuPreset> k = {
      {"navigation", "navigation grade (FOG, SINS-500 class): static alignment, today's defaults",
       0.05, 0.2, 720.0, 50.0, 100.0, 960.0, AlignmentMethod::kStatic,
       1.0, 1000.0, 1000.0, 300.0, 30.0, 1e5, 3600.0},
      {"tactical", "tactical grade (1-10 deg/h, ~1 mg): alignment auto",
       0.15, 5.0, 600.0, 100.0, 1000.0, 600.0, AlignmentMethod::kAuto,
       20.0, 3000.0, 3000.0, 1000.0, 10.0, 1e5, 3600.0},
      {"mems", "MEMS (~0.1 deg/s, ~10 mg turn-on): alignment auto (in motion when the gyros cannot gyrocompass)",
       0.6, 360.0, 1000.0, 300.0, 10000.0, 1000.0, AlignmentMethod::kAuto,
       1800.0, 20000.0, 20000.0, 3600.0, 5.0, 2e4, 36000.0},
  };
  return k;
}

const ImuPreset* FindImuPreset(std::string_view name) {
  for (const auto& p : ImuPresets()) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

Expected<std::string> PresetNamedByDrives(const std::vector<const io::DriveMetadata*>& drives) {
  std::string name, from;
  for (const io::DriveMetadata* m : drives) {
    if (m == nullptr || m->imu_preset.empty()) continue;
    if (FindImuPreset(m->imu_preset) == nullptr) {
      return BadInput(m->name, 0, "meta.imu_preset",
                      "unknown preset \"" + m->imu_preset + "\" (navigation, tactical, mems)");
    }
    if (!name.empty() && name != m->imu_preset) {
      return Error{ErrorCode::kBadUsage, m->name, 0, "meta.imu_preset",
                   "names preset \"" + m->imu_preset + "\", drive " + from + " names \"" + name +
                       "\"; state one with --preset"};
    }
    name = m->imu_preset;
    from = m->name;
  }
  return name;
}

Status ResolveConfigPreset(const std::string& option, const std::string& config_path,
                           const std::vector<const io::DriveMetadata*>& drives, nlohmann::json* j, std::string* note) {
  if (!j->is_object()) return BadInput(config_path, 0, "", "config must be a JSON object");
  if (!option.empty()) {
    if (j->contains("preset") && (*j)["preset"] != option) {
      return Error{ErrorCode::kBadUsage, config_path, 0, "preset",
                   "config says preset " + (*j)["preset"].dump() + ", --preset says \"" + option + "\""};
    }
    (*j)["preset"] = option;
  }
  auto named = PresetNamedByDrives(drives);
  if (!named) return named.error();
  if (named->empty()) return {};
  std::string n;
  if (!j->contains("preset")) {
    (*j)["preset"] = *named;
    n = "preset " + *named + " (named by the drive's import mapping)";
  } else if ((*j)["preset"] != *named) {
    n = "preset " + (*j)["preset"].get<std::string>() + " (the config or --preset; the drive's import mapping names " +
        *named + ")";
  }
  if (note != nullptr) *note = n;
  return {};
}

void ApplyImuPreset(const ImuPreset& p, ReplayConfig* c) {
  c->preset = p.name;
  auto& f = c->filter;
  f.gyro_arw_rad_per_sqrt_s = Vec3::Constant(p.gyro_arw_deg_per_sqrt_h * kDegToRad / 60.0);
  f.accel_vrw_mps_per_sqrt_s = Vec3::Constant(p.accel_vrw_ug_per_sqrt_hz * kUgToMps2);
  f.gyro_bias = filter::GaussMarkov3::FromTau(Vec3::Constant(p.gyro_drift_sigma_deg_per_h * kDegPerHToRadPerS),
                                              Vec3::Constant(p.gyro_drift_tau_s));
  f.accel_bias = filter::GaussMarkov3::FromTau(Vec3::Constant(p.accel_bias_sigma_ug * kUgToMps2),
                                               Vec3::Constant(p.accel_bias_tau_s));
  c->alignment_method = p.alignment;
}

}  // namespace sinsid::replay
