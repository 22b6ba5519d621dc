#pragma once
// Checks applied on every load (text importers, binary reader, simulator
// output): monotonic time, duplicate stamps, NaN/Inf, physically absurd
// values, gaps. Truncated records and wrong column counts are detected by the
// parsers and routed through the same Reject() so that strict and tolerant
// modes behave identically for every format.
#include <cstdint>
#include <string>
#include <vector>

#include "sinsid/core/status.hpp"
#include "sinsid/io/drive.hpp"

namespace sinsid::io {

struct LoadOptions {
  /// Strict (default): the first bad record is an error (exit 2).
  /// Tolerant: bad records are skipped and listed in LoadReport::skipped.
  bool tolerant = false;
  /// A gap is a step larger than gap_factor / nominal rate (reported, never filled).
  double gap_factor = 1.5;
  /// Plausibility limits (beyond any IMU or vehicle this tool is meant for).
  double max_abs_rate_radps = 50.0;        ///< ~2900 deg/s
  double max_abs_specific_force_mps2 = 500.0;  ///< ~51 g
  double min_height_m = -2000.0;
  double max_height_m = 100000.0;
  double max_abs_velocity_mps = 2000.0;
  double min_temperature_degC = -80.0;
  double max_temperature_degC = 150.0;
  /// GNSS heights above mean sea level are converted to ellipsoidal with
  /// h = H_msl + geoid_offset_m (RTKLIB .pos with hMSL; rtklib importer only).
  double geoid_offset_m = 0.0;
  /// Threads for the checks of a drive file (ReadDriveFile): 2 hashes the
  /// IMU records on a second thread while the rest is checked. The same
  /// checks and the same errors, in the same order, as with 1.
  int check_threads = 1;
};

struct SkippedRecord {
  std::string file;
  int64_t line = 0;  ///< 1-based line (text) or record index (binary)
  std::string field;
  std::string reason;
};

struct TimeGap {
  std::string stream;          ///< "imu" or "gnss"
  size_t index_after = 0;      ///< index of the first sample after the gap
  TimeNs t_before_ns = 0;
  TimeNs t_after_ns = 0;
  [[nodiscard]] double length_s() const { return NsToS(t_after_ns - t_before_ns); }
};

struct LoadReport {
  std::vector<SkippedRecord> skipped;
  std::vector<TimeGap> imu_gaps;
  std::vector<TimeGap> gnss_gaps;   ///< GNSS outages (availability gaps)
  size_t gnss_epochs_dropped_unavailable = 0;  ///< e.g. gnss-ins-sim visibility 0
  std::vector<std::string> notes;
};

/// Route a bad record: strict -> returns the error; tolerant -> logs it in
/// `report` and returns OK so the caller skips the record.
Status Reject(Error e, const LoadOptions& opt, LoadReport* report);

/// Per-record checks for a stream being parsed in time order. Keeps the last
/// accepted time so that a rejected record does not poison the next check.
class ImuRecordChecker {
 public:
  ImuRecordChecker(const LoadOptions& opt, GyroSignal gs, AccelSignal as)
      : opt_(opt), gs_(gs), as_(as) {}
  /// Check one record; `file`/`line` name it in the error.
  [[nodiscard]] Status Check(const ImuRecord& r, const std::string& file, int64_t line) const;
  /// Check optional temperatures.
  [[nodiscard]] Status CheckTemperature(const ImuTemperature& t, const std::string& file,
                                        int64_t line) const;
  /// Mark r as accepted (advances the time reference).
  void Accept(const ImuRecord& r) { last_t_ns_ = r.t_ns; has_last_ = true; }

 private:
  LoadOptions opt_;
  GyroSignal gs_;
  AccelSignal as_;
  TimeNs last_t_ns_ = 0;
  bool has_last_ = false;
};

class GnssEpochChecker {
 public:
  explicit GnssEpochChecker(const LoadOptions& opt) : opt_(opt) {}
  [[nodiscard]] Status Check(const GnssEpoch& g, const std::string& file, int64_t line) const;
  void Accept(const GnssEpoch& g) { last_t_ns_ = g.t_ns; has_last_ = true; }

 private:
  LoadOptions opt_;
  TimeNs last_t_ns_ = 0;
  bool has_last_ = false;
};

/// Median sample rate of a time series (Hz); 0 when fewer than 2 samples.
double MedianRateHz(const std::vector<TimeNs>& t_ns);

/// Find gaps in both streams against the nominal rates in drive.meta (or the
/// median rate when a nominal rate is 0) and store them in `report`.
void FindGaps(const Drive& drive, const LoadOptions& opt, LoadReport* report);

/// Whole-drive check, used after import and after reading a binary drive:
/// every record against the per-record checks, channel sizes, metadata sanity.
/// `file` names the drive in errors; binary records are 0-based indices.
[[nodiscard]] Status ValidateDrive(const Drive& drive, const std::string& file,
                                   const LoadOptions& opt);

}  // namespace sinsid::io
