#pragma once
// One Allan analysis from its inputs (paths) and its options (the names of
// `sinsid allan`'s flags). `sinsid allan` and a service job (`sinsid serve`)
// both call RunAllanJob, so that they read the record, fit the noise models
// and write the outputs in one way (docs/noise.md).
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/core/status.hpp"

namespace sinsid::noise {

struct AllanRequest {
  std::vector<std::string> inputs;   ///< INPUT...: .sdrv drive, raw float64 .bin, or (gzip) CSV files
  std::string output;                ///< -o/--out: output folder
  std::string format = "auto";       ///< --format: auto|sdrv|f64|csv
  double rate_hz = 0.0;              ///< --rate-hz: sample rate of f64/CSV records
  std::string gyro_unit = "rad_per_s";  ///< --gyro-unit
  std::string accel_unit = "m_per_s2";  ///< --accel-unit
  std::string quantity = "gyro";     ///< --quantity: f64 records, gyro|accel
  std::string axis = "x";            ///< --axis: f64 records, x|y|z
  int points_per_octave = 4;         ///< --points-per-octave
  int gm_terms = 2;                  ///< --gm-terms: number of Gauss-Markov terms
  bool robust = false;               ///< --robust: MAD outlier screen + Huber loss
  double outlier_k = 10.0;           ///< --outlier-k
  bool force = false;                ///< --force: replace existing output files
};

/// From a JSON object whose keys are the flag names without "--" ("inputs",
/// "output", "format", "rate-hz", "gyro-unit", "accel-unit", "quantity",
/// "axis", "points-per-octave", "gm-terms", "robust", "outlier-k", "force").
/// Unknown keys and wrong types are errors naming the key; absent keys keep
/// the defaults of the flags.
Expected<AllanRequest> AllanRequestFromJson(const nlohmann::json& j, const std::string& where);
nlohmann::json ToJson(const AllanRequest& r);

/// Reads the record (format "auto": by the first input's extension), per
/// channel computes the Allan deviation, the IEEE and Gauss-Markov fits and the
/// autocovariance GM fit, and writes into request.output (created if needed;
/// existing files replaced only with force): allan.json, noise-priors.json,
/// allan_<channel>.csv and acf_<channel>.csv.
Status RunAllanJob(const AllanRequest& request);

}  // namespace sinsid::noise
