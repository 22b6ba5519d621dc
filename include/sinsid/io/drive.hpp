#pragma once
// The recorded drive: what every importer produces, the binary format stores,
// the simulator writes and the replay engine consumes.
//
// Memory layout is chosen for the replay: IMU records are a contiguous array
// of fixed-size PODs (56 bytes), which is also their layout in the binary
// drive file, so a load is one bulk read and the replay streams through it.
// Optional per-sample channels (temperatures, status) are parallel arrays,
// empty when the recording has none.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "sinsid/core/sample_array.hpp"
#include "sinsid/core/conventions.hpp"
#include "sinsid/core/time.hpp"

namespace sinsid::io {

/// What the gyro channel of an IMU record holds (explicit, never guessed).
enum class GyroSignal : uint8_t {
  kAngularRate_radps = 0,    ///< omega_is_s sampled at t (rad/s)
  kAngleIncrement_rad = 1,   ///< integral of omega_is_s over (t_prev, t] (rad)
};
/// What the accelerometer channel holds.
enum class AccelSignal : uint8_t {
  kSpecificForce_mps2 = 0,       ///< f_s sampled at t (m/s^2)
  kVelocityIncrement_mps = 1,    ///< integral of f_s over (t_prev, t] (m/s)
};

/// One IMU sample in the sensor frame s (see DriveMetadata::q_b_s).
/// Representation given by ImuSeries::gyro_signal / accel_signal.
struct ImuRecord {
  TimeNs t_ns = 0;           ///< sample (end-of-interval for increments) time
  double gyro[3] = {0, 0, 0};   ///< per ImuSeries::gyro_signal, sensor axes x,y,z
  double accel[3] = {0, 0, 0};  ///< per ImuSeries::accel_signal, sensor axes x,y,z
};
static_assert(sizeof(ImuRecord) == 56, "ImuRecord is a packed 56-byte POD");

/// Optional sensor temperatures (deg C) per axis, parallel to ImuSeries::records.
struct ImuTemperature {
  float gyro_degC[3] = {0, 0, 0};
  float accel_degC[3] = {0, 0, 0};
};
static_assert(sizeof(ImuTemperature) == 24);

/// Per-sample status bits (parallel to records when present).
enum ImuStatusBits : uint16_t {
  kImuStatusOk = 0,
  kImuStatusGyroInvalid = 1u << 0,
  kImuStatusAccelInvalid = 1u << 1,
  kImuStatusSaturated = 1u << 2,
  kImuStatusSimulatedFault = 1u << 3,  ///< set by the simulator where it injected a fault
};

struct ImuSeries {
  GyroSignal gyro_signal = GyroSignal::kAngularRate_radps;
  AccelSignal accel_signal = AccelSignal::kSpecificForce_mps2;
  SampleArray<ImuRecord> records;
  SampleArray<ImuTemperature> temperature;  ///< empty, or records.size()
  SampleArray<uint16_t> status;             ///< empty, or records.size(); ImuStatusBits
};

/// GNSS solution quality (RTKLIB Q numbering where it applies).
enum class GnssFix : uint8_t {
  kNone = 0,      ///< no solution (outage); such epochs are not stored by importers
  kRtkFixed = 1,
  kRtkFloat = 2,
  kSbas = 3,
  kDgnss = 4,
  kSingle = 5,
  kPpp = 6,
  kSimulated = 7,  ///< simulator output (noise model known)
};

/// One GNSS epoch: antenna position/velocity. Velocity is always stored in
/// ENU (importers convert from NED/NEU); has_velocity says whether it exists.
struct GnssEpoch {
  TimeNs t_ns = 0;
  double lat_rad = 0.0;   ///< geodetic latitude
  double lon_rad = 0.0;   ///< longitude
  double h_m = 0.0;       ///< ellipsoidal height (importers apply geoid offsets)
  Vec3 v_enu_mps = Vec3::Zero();          ///< V_E, V_N, V_U of the antenna
  Vec3 sigma_pos_enu_m = Vec3::Constant(-1.0);   ///< 1-sigma E, N, U; <0: unknown
  Vec3 sigma_vel_enu_mps = Vec3::Constant(-1.0); ///< 1-sigma; <0: unknown
  GnssFix fix = GnssFix::kSingle;
  bool has_velocity = false;
  uint8_t num_sats = 0;   ///< 0: unknown
};

/// A point on the timing diagram (paper section 3: coarse alignment 0-100 s,
/// fine alignment 100-600 s, navigation after 600 s), on the drive time base.
struct TimingDiagram {
  TimeNs coarse_align_start_ns = 0;
  TimeNs fine_align_start_ns = 0;
  TimeNs navigation_start_ns = 0;
  bool present = false;  ///< false: not known for this drive
};

/// Geodetic position (rad, rad, m).
struct GeodeticPosition {
  double lat_rad = 0.0;
  double lon_rad = 0.0;
  double h_m = 0.0;
};

struct SourceFile {
  std::string path;    ///< as given on import
  std::string sha256;  ///< of the file's bytes
  std::string role;    ///< e.g. "imu", "gnss", "time_tag", "scenario"
};

struct DriveMetadata {
  std::string name;
  std::string time_base = "unknown";  ///< "gpst_sow", "gpst_unix", "sim", "boot", ...
  /// Mounting: rotates sensor-frame vectors into the body frame, v_b = q_b_s * v_s.
  Quat q_b_s = Quat::Identity();
  Vec3 lever_arm_b_m = Vec3::Zero();   ///< GNSS antenna w.r.t. IMU, body axes (m)
  double imu_rate_hz = 0.0;            ///< nominal
  double gnss_rate_hz = 0.0;           ///< nominal
  TimingDiagram timing;
  std::optional<GeodeticPosition> initial_alignment_position;  ///< the paper's PIA
  std::vector<SourceFile> sources;
  std::string importer;                ///< format that produced it
  /// IMU grade preset named by the import mapping ("navigation", "tactical",
  /// "mems"; replay/preset.hpp), empty when none: the replay and identify
  /// default when neither the config nor --preset names one.
  std::string imu_preset;
};

struct Drive {
  DriveMetadata meta;
  ImuSeries imu;
  std::vector<GnssEpoch> gnss;
  /// DriveContentSha256 of this content as read from a drive file's header
  /// (written there by WriteDriveFile; the file's XXH3 trailer covers the
  /// header, so it matches the sections that were checked with it). Empty for
  /// a drive built in memory or read from an older file: then it is computed.
  /// Code that changes a loaded drive's content must clear it.
  std::string content_sha256;
};

}  // namespace sinsid::io
