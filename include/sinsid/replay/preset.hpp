#pragma once
// IMU grade presets (issue 13): one name sets the replay's noise model,
// Gauss-Markov priors and alignment method, and the identification's default
// priors and bounds, so that a MEMS or tactical unit is not replayed and
// identified with a navigation-grade FOG's assumptions. A preset is applied
// first; every key of a config file still overrides it.
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/replay/replay.hpp"

namespace sinsid::replay {

struct ImuPreset {
  std::string name;
  std::string description;
  // Replay noise model (filter): white noise and one Gauss-Markov process per axis.
  double gyro_arw_deg_per_sqrt_h = 0, gyro_drift_sigma_deg_per_h = 0, gyro_drift_tau_s = 0;
  double accel_vrw_ug_per_sqrt_hz = 0, accel_bias_sigma_ug = 0, accel_bias_tau_s = 0;
  AlignmentMethod alignment = AlignmentMethod::kStatic;
  // Identification: default 1-sigma priors around the factory values (when the
  // config states none) and the bounds of the GM correlation times.
  double prior_gyro_turn_on_deg_per_h = 0, prior_accel_turn_on_ug = 0;
  double prior_scale_factor_ppm = 0, prior_misalignment_arcsec = 0;
  double tau_lower_s = 0, tau_upper_s = 0;
  double gyro_turn_on_bound_deg_per_h = 0;  ///< |turn-on bias| bound
};

/// The presets: "navigation" (FOG, SINS-500 class: the defaults), "tactical",
/// "mems". Null when the name is unknown.
const ImuPreset* FindImuPreset(std::string_view name);
const std::vector<ImuPreset>& ImuPresets();

/// Sets the filter noise model and the alignment method of `c`, and
/// c->preset (read by ident::BindParameters for the priors and bounds).
void ApplyImuPreset(const ImuPreset& p, ReplayConfig* c);

/// The preset the drives' import mappings name (io::DriveMetadata::imu_preset),
/// for a config that names none; "" when no drive names one. Errors: an
/// unknown name, or drives that name different presets.
Expected<std::string> PresetNamedByDrives(const std::vector<const io::DriveMetadata*>& drives);

/// The preset of a replay config object (JSON) from, in order: its own
/// "preset" key, `option` (--preset; naming a different one than the config
/// is an error: which one would be meant?), the drives' import mappings.
/// *note (if given) says when the drives' preset was taken or overridden.
Status ResolveConfigPreset(const std::string& option, const std::string& config_path,
                           const std::vector<const io::DriveMetadata*>& drives, nlohmann::json* config,
                           std::string* note = nullptr);

}  // namespace sinsid::replay
