#pragma once
// Static records for noise analysis and static calibration: minimal readers
// (raw float64, gzip/plain CSV with a header, imu_tk ASCII `t x y z`), the
// static-interval detector (imu_tk style: sliding-window variance magnitude)
// and the extraction of the static phase of a drive.
#include <cstddef>
#include <string>
#include <vector>

#include "sinsid/core/conventions.hpp"
#include "sinsid/core/status.hpp"
#include "sinsid/io/drive.hpp"
#include "sinsid/noise/noise_model.hpp"

namespace sinsid::noise {

/// One sensor axis, uniformly sampled, in SI (rad/s or m/s^2).
struct StaticChannel {
  std::string name;  ///< e.g. "gyro_x"
  SensorKind kind = SensorKind::kGyro;
  std::string axis;  ///< "x", "y", "z"
  std::vector<double> y;
};

struct StaticRecord {
  std::string source;
  double rate_hz = 0.0;
  std::vector<StaticChannel> channels;
  std::vector<std::string> notes;  ///< unit assumptions, conversions, selections
};

/// Scale from a unit name to SI: rad_per_s, deg_per_s, deg_per_h, m_per_s2, g, ug.
Expected<double> UnitToSi(const std::string& unit);

/// Raw little-endian float64 values, no header (one channel), multiplied by `to_si`.
Expected<StaticRecord> ReadRawF64(const std::string& path, double rate_hz, SensorKind kind, const std::string& axis,
                                  double to_si);

/// Comma-separated text, gzip or plain (zlib reads both), one header line.
/// Columns named gyro_<axis> become gyro channels, acc_<axis>/accel_<axis>
/// accelerometer channels; others are ignored (noted). Several files are
/// concatenated in the given order (they must have the same header).
Expected<StaticRecord> ReadCsvRecord(const std::vector<std::string>& paths, double rate_hz, double gyro_to_si,
                                     double accel_to_si);

/// A triad time series as read (no unit conversion): imu_tk data files.
struct TriadSeries {
  std::string source;
  std::vector<double> t_s;
  std::vector<Vec3> xyz;
};
/// imu_tk ASCII: whitespace-separated `t x y z` per line, no header.
Expected<TriadSeries> ReadImuTkTriad(const std::string& path);

/// Half-open sample index range [begin, end).
struct StaticInterval {
  size_t begin = 0;
  size_t end = 0;
  [[nodiscard]] size_t size() const { return end - begin; }
};

/// imu_tk's detector: sample i is static when |var_w(x), var_w(y), var_w(z)|
/// over the centred window of `window` samples is below `threshold`
/// (units of x squared). O(n) with running sums.
std::vector<StaticInterval> DetectStaticIntervals(const std::vector<Vec3>& x, double threshold, int window = 101);

/// Number of samples of the initial interval of `duration_s`: up to and
/// including the sample nearest to t_s[0] + duration_s (imu_tk's
/// DataInterval::initialInterval); all samples when the record is shorter.
size_t InitialIntervalSize(const std::vector<double>& t_s, double duration_s);

/// |per-axis variance| (unbiased) of x over the initial interval of duration_s.
double InitialVarianceNorm(const std::vector<Vec3>& x, const std::vector<double>& t_s, double duration_s);

struct DriveStaticOptions {
  int window = 101;
  /// Static when the window variance magnitude < multiplier * that of the
  /// first init_duration_s, or < threshold_mps2_sq when that is positive.
  double threshold_multiplier = 3.0;
  double init_duration_s = 30.0;
  double threshold_mps2_sq = 0.0;
  double min_duration_s = 60.0;
};
/// The longest static interval of a drive (detected on the accelerometers) as
/// a StaticRecord of six channels in SI; increments are divided by their dt.
Expected<StaticRecord> StaticRecordFromDrive(const io::Drive& drive, const std::string& name,
                                             const DriveStaticOptions& opt);

}  // namespace sinsid::noise
