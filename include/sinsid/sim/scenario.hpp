#pragma once
// Simulation scenario (docs/simulator.md, schemas/scenario.schema.json):
// start point, motion segments, IMU error model, GNSS model, timing diagram.
// Parsed from JSON with edge units in every key; held in SI here.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/core/conventions.hpp"
#include "sinsid/core/status.hpp"
#include "sinsid/io/drive.hpp"
#include "sinsid/sensor/calibration.hpp"

namespace sinsid::sim {

enum class SegmentKind { kStatic, kCruise, kAccelerate, kBrake, kStop, kTurn, kClimb, kRoll };
const char* SegmentKindName(SegmentKind k);

/// One motion segment. Every change is a smooth pulse with raised-cosine edges
/// of length transition_s (docs/simulator.md section 2): rates (acceleration,
/// yaw rate) for speed and heading, angles (pitch, roll) for attitude.
struct Segment {
  SegmentKind kind = SegmentKind::kCruise;
  double duration_s = 0.0;
  double transition_s = 1.0;                ///< clipped to duration_s / 2
  std::optional<double> accel_mps2;         ///< accelerate (>0) / brake (stored <0)
  std::optional<double> target_speed_mps;   ///< accelerate / brake alternative
  std::optional<double> yaw_rate_radps;     ///< turn: plateau yaw rate (+ = right, clockwise)
  std::optional<double> turn_angle_rad;     ///< turn: total heading change alternative
  std::optional<double> pitch_rad;          ///< climb: plateau pitch (+ = nose up)
  std::optional<double> vertical_rate_mps;  ///< climb alternative, at the entry speed
  std::optional<double> roll_rad;           ///< roll, or bank during a turn (+ = right wing down)
  std::string key;                          ///< JSON path it came from (error messages); may be empty
};

/// First-order Gauss-Markov process per axis (paper eqs. 9-10); sigma 0 = off.
struct GaussMarkov3 {
  Vec3 sigma = Vec3::Zero();              ///< stationary 1-sigma, rad/s or m/s^2
  Vec3 tau_s = Vec3::Constant(3600.0);    ///< correlation time
};

/// Error model of one triad. Everything in SI.
struct TriadErrorModel {
  sensor::TriadCalibration calibration;   ///< fixed bias, scale factors, misalignment, thermal terms
  Vec3 turn_on_bias_sigma = Vec3::Zero(); ///< random constant per run (rad/s or m/s^2)
  GaussMarkov3 gauss_markov;              ///< correlated drift / bias
  Vec3 white_noise_density = Vec3::Zero();///< ARW rad/sqrt(s) or VRW (m/s)/sqrt(s)
  double quantum = 0.0;                   ///< LSB of the output: rad or m/s (increments), rad/s or m/s^2 (rates); 0 = off
  double range = 0.0;                     ///< full scale, rad/s or m/s^2 (outputs are clipped and flagged)
};

/// Sensor temperature: T(t) = final + (start - final) exp(-t/tau) + ramp * t.
struct TemperatureProfile {
  double start_degC = 25.0;
  double final_degC = 25.0;
  double tau_s = 1200.0;
  double ramp_degC_per_s = 0.0;
  [[nodiscard]] double At(double t_s) const;
};

enum class FaultKind { kSpike, kStuck, kDropout, kSaturation };
const char* FaultKindName(FaultKind k);
enum class SensorKind { kGyro, kAccel };

/// A malfunction injected at a chosen time (flagged kImuStatusSimulatedFault).
struct Fault {
  FaultKind kind = FaultKind::kSpike;
  SensorKind sensor = SensorKind::kGyro;   ///< not used by dropouts
  int axis = 0;                            ///< 0, 1, 2 (x, y, z); not used by dropouts
  double t_s = 0.0;                        ///< start
  double duration_s = 0.0;                 ///< 0: one sample
  double magnitude = 0.0;                  ///< spike: added rate (rad/s) or specific force (m/s^2)
  double sign = 1.0;                       ///< saturation: +1 or -1 full scale
};

struct TimeWindow {
  double start_s = 0.0;
  double end_s = 0.0;
};

struct GnssModel {
  double rate_hz = 1.0;
  Vec3 sigma_pos_enu_m = Vec3(1.5, 1.5, 3.0);
  Vec3 sigma_vel_enu_mps = Vec3(0.05, 0.05, 0.1);
  bool has_velocity = true;
  Vec3 lever_arm_b_m = Vec3::Zero();       ///< antenna w.r.t. IMU in body axes (FRD)
  std::vector<TimeWindow> outages;         ///< explicit outage windows
  bool urban = false;                      ///< random availability pattern
  double urban_start_s = 0.0;
  double urban_end_s = 1e300;
  double urban_mean_available_s = 60.0;    ///< exponential durations
  double urban_mean_outage_s = 5.0;
  double outlier_probability = 0.0;        ///< per epoch
  double outlier_magnitude_m = 0.0;        ///< 3-D position jump of an outlier
};

struct Scenario {
  std::string name = "scenario";
  uint64_t seed = 1;
  io::GeodeticPosition start;              ///< rad, rad, m
  double start_heading_rad = 0.0;
  double imu_rate_hz = 200.0;
  bool output_increments = true;           ///< increments (default) or rates at the sample time
  TriadErrorModel gyro;
  TriadErrorModel accel;
  TemperatureProfile temperature;
  std::vector<Fault> faults;
  GnssModel gnss;
  bool gnss_enabled = true;
  io::TimingDiagram timing;                ///< present = false when the scenario gives none
  double truth_rate_hz = 10.0;
  int truth_substeps = 0;                  ///< quadrature substeps per IMU interval; 0 = auto (<= 2 ms)
  std::vector<Segment> segments;           ///< after expanding "repeat" blocks
  // Provenance (filled by the caller that read the file).
  std::string source_path;
  std::string source_sha256;

  [[nodiscard]] double duration_s() const;
};

/// Parse a scenario. `where` names the source in errors ("scenario.json");
/// errors name the key path, e.g. "motion.segments[3].duration_s".
Expected<Scenario> ParseScenario(const nlohmann::json& j, const std::string& where);
/// Read and parse a scenario file (fills source_path and source_sha256).
Expected<Scenario> LoadScenarioFile(const std::string& path);
/// The scenario with every parameter resolved: SI values and edge units side by side.
nlohmann::json ResolvedScenarioJson(const Scenario& s);

/// A perfect IMU and GNSS (no errors), the given segments; for tests.
Scenario PerfectScenario(const io::GeodeticPosition& start, double heading_rad, double imu_rate_hz,
                         std::vector<Segment> segments);

}  // namespace sinsid::sim
