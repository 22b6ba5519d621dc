#pragma once
// Truth simulator (docs/simulator.md): integrates the scenario's motion on
// WGS-84 with normal gravity, Earth rate and transport rate, produces exact
// IMU increments of that motion, applies the sensor error model and the GNSS
// model, and returns the drive plus the truth.
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/core/status.hpp"
#include "sinsid/io/drive.hpp"
#include "sinsid/ins/mechanization.hpp"
#include "sinsid/sim/scenario.hpp"

namespace sinsid::sim {

/// Truth at one instant (POD, 216 bytes; the record layout of the truth file).
struct TruthRecord {
  TimeNs t_ns = 0;
  double lat_rad = 0.0, lon_rad = 0.0, h_m = 0.0;   ///< IMU position
  double v_enu_mps[3] = {0, 0, 0};
  double q_n_b[4] = {1, 0, 0, 0};                   ///< [w, x, y, z], body FRD to ENU
  double heading_rad = 0.0, pitch_rad = 0.0, roll_rad = 0.0;
  double gyro_gm_radps[3] = {0, 0, 0};              ///< Gauss-Markov drift only
  double accel_gm_mps2[3] = {0, 0, 0};              ///< Gauss-Markov bias only
  double gyro_bias_radps[3] = {0, 0, 0};            ///< total additive: b(T) + turn-on + GM
  double accel_bias_mps2[3] = {0, 0, 0};
  double temperature_degC = 0.0;
};
static_assert(sizeof(TruthRecord) == 216);

/// A malfunction as realized (sample indices into drive.imu.records).
struct FaultEvent {
  FaultKind kind = FaultKind::kSpike;
  SensorKind sensor = SensorKind::kGyro;
  int axis = 0;
  TimeNs t_start_ns = 0, t_end_ns = 0;  ///< affected sample times [start, end]
  int64_t samples = 0;                  ///< affected (or dropped) samples
};

struct Truth {
  double rate_hz = 0.0;
  std::vector<TruthRecord> records;     ///< from t = 0 at rate_hz (on IMU sample times)
  Vec3 gyro_turn_on_bias_radps = Vec3::Zero();   ///< realized
  Vec3 accel_turn_on_bias_mps2 = Vec3::Zero();
  std::vector<FaultEvent> faults;
  std::vector<TimeWindow> gnss_outages;          ///< explicit + urban, as realized (s)
  std::vector<TimeNs> gnss_outlier_t_ns;         ///< epochs that carry an outlier
  nlohmann::json scenario_resolved;              ///< ResolvedScenarioJson
  uint64_t seed = 0;

  /// State at record i as a NavState (for comparisons with a mechanization).
  [[nodiscard]] ins::NavState StateAt(size_t i) const;
};

struct SimulationResult {
  io::Drive drive;
  Truth truth;
};

/// Run the scenario. Deterministic for a given scenario (including seed).
Expected<SimulationResult> Simulate(const Scenario& scenario);

/// Truth file: "SINSIDTR" | u32 version | u32 header bytes | header JSON |
/// u64 record count | TruthRecord[count] | 64 hex chars SHA-256 of the records.
/// Refuses to replace an existing file unless `overwrite`.
Status WriteTruth(const Truth& truth, const std::string& path, bool overwrite);
Expected<Truth> ReadTruth(const std::string& path);
/// CSV form of the records (one line per record, header line with units).
Status WriteTruthCsv(const Truth& truth, const std::string& path, bool overwrite);

}  // namespace sinsid::sim
