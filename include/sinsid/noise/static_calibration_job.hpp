#pragma once
// One multi-position static calibration (Tedaldi et al. 2014 / imu_tk) from
// its inputs (imu_tk-format `t x y z` files) and its options (the names of
// `sinsid calibrate-static`'s flags). `sinsid calibrate-static` and a service
// job (`sinsid serve`) both call RunStaticCalibrationJob, so that they read,
// calibrate, check plausibility and write the outputs in one way.
#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "sinsid/core/status.hpp"
#include "sinsid/noise/multipos_calibration.hpp"

namespace sinsid::noise {

struct StaticCalibrationRequest {
  std::string acc;                  ///< --acc: accelerometer file, imu_tk ASCII 't x y z'
  std::string gyro;                 ///< --gyro: gyro file, same time stamps
  std::string output;               ///< -o/--out: output folder
  double gravity = 9.81744;         ///< --gravity: local gravity magnitude (m/s^2)
  double init_static_s = 50.0;      ///< --init-static-s: initial static interval (s)
  double offset_counts = 0.0;       ///< --offset-counts: raw zero offset
  double acc_counts_per_si = 0.0;   ///< --acc-counts-per-si (0: estimated, ellipsoid start)
  double gyro_counts_per_si = 1.0;  ///< --gyro-counts-per-si (1: the input is rad/s)
  std::string gyro_cost = "imu_tk"; ///< --gyro-cost: imu_tk|windows
  std::string acc_samples = "first";///< --acc-samples: first|centred
  bool rescale_counts = false;      ///< --rescale-counts
  bool allow_implausible = false;   ///< --allow-implausible: write an implausible result anyway
  bool force = false;               ///< --force: replace existing output files
};

/// From a JSON object whose keys are the flag names without "--" ("acc",
/// "gyro", "output", "gravity", "init-static-s", "offset-counts",
/// "acc-counts-per-si", "gyro-counts-per-si", "gyro-cost", "acc-samples",
/// "rescale-counts", "allow-implausible", "force"). Unknown keys and wrong
/// types are errors naming the key; absent keys keep the defaults of the flags.
Expected<StaticCalibrationRequest> StaticCalibrationRequestFromJson(const nlohmann::json& j, const std::string& where);
nlohmann::json ToJson(const StaticCalibrationRequest& r);

/// The flag of calibrate-static that sets a library option
/// ("gyro_raw.counts_per_si" -> "--gyro-counts-per-si"; others unchanged).
std::string StaticCalibrationFlagOf(const std::string& option);

/// Reads both files, calibrates and writes into request.output (created if
/// needed; existing files replaced only with force): calibration.json,
/// calibration_report.json, static_poses.csv. An implausible result is a
/// kBadInput error whose field and message name the flag to fix, unless
/// allow_implausible (then the findings are in calibration_report.json).
/// `finding`, when set, receives each plausibility finding as one line
/// "<severity>: <message> [<flag>]" before the files are written.
Expected<MultiPosResult> RunStaticCalibrationJob(const StaticCalibrationRequest& request,
                                                 const std::function<void(const std::string&)>& finding = {});

}  // namespace sinsid::noise
