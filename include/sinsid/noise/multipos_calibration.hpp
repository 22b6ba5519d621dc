#pragma once
// Multi-position static calibration without external equipment (Tedaldi,
// Pretto, Menegatti, ICRA 2014; the imu_tk procedure):
//  1. static intervals from the accelerometer window variance, threshold =
//     multiplier * that of the initial static interval, multipliers 2..10;
//  2. accelerometer: |K_a^-1 (y - b_a)| = g over the selected samples (Ceres),
//     keeping the multiplier of least cost;
//  3. gyro bias = mean over the initial static interval; gyro K_g from
//     integrating the compensated rates between consecutive static poses and
//     rotating the gravity direction of one pose into the next.
//
// Model (sensor/calibration.hpp): y = K x + b, K = I + diag(sf) + M. Raw
// counts X map to the nominal SI reading y by RawCountsConversion,
//   y = (X - offset_counts) / counts_per_si          (per axis),
// so X = counts_per_si .* (K x + b) + offset_counts. imu_tk's X' = T K (X - B)
// is the same model with T K = (diag(counts_per_si) K)^-1 and
// B = counts_per_si .* b + offset_counts (docs/noise.md sec. 4).
// Accelerometer frame convention (imu_tk's): the body frame has z along the
// accelerometer z axis and y in the accelerometer y-z plane, so K_a is upper
// triangular (M(1,0) = M(2,0) = M(2,1) = 0). Gyro K_g is general.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/core/conventions.hpp"
#include "sinsid/core/status.hpp"
#include "sinsid/noise/static_record.hpp"
#include "sinsid/sensor/calibration.hpp"

namespace sinsid::noise {

struct RawCountsConversion {
  Vec3 counts_per_si = Vec3::Ones();   ///< counts per (m/s^2) or per (rad/s)
  Vec3 offset_counts = Vec3::Zero();
  [[nodiscard]] Vec3 ToSi(const Vec3& X) const { return (X - offset_counts).cwiseQuotient(counts_per_si); }
};
nlohmann::json ToJson(const RawCountsConversion& r);

/// A calibration in imu_tk's form: X' = T * diag(K) * (X - B).
struct ImuTkTriad {
  Mat3 T = Mat3::Identity();
  Vec3 K = Vec3::Ones();
  Vec3 B = Vec3::Zero();
};
nlohmann::json ToJson(const ImuTkTriad& t);
/// Our model + raw conversion -> imu_tk form, and back.
ImuTkTriad ToImuTk(const sensor::TriadCalibration& c, const RawCountsConversion& raw);
sensor::TriadCalibration FromImuTk(const ImuTkTriad& t, const RawCountsConversion& raw);

/// Which samples of a static interval enter the accelerometer fit.
enum class PoseSampleSelection {
  kFirst,    ///< the first interval_n_samples (imu_tk's extractIntervalsSamples)
  kCentred,  ///< the centred interval_n_samples (away from the transitions)
};

/// Definition of the gyro cost r_i = R_i^T g_i - g_{i+1} (docs/noise.md sec. 4).
enum class GyroCostDefinition {
  /// imu_tk's: g_i = mean of the calibrated accelerometer over the whole
  /// static interval i; rates integrated from the last sample of interval i to
  /// the sample before interval i+1 (the motion only), RK4 on the quaternion
  /// with omega at both ends and their mean at the midpoint, renormalised.
  kImuTk,
  /// g_i from the selected accelerometer samples; integrated from the last
  /// selected sample of pose i to the first of pose i+1 (also static parts),
  /// trapezoidal rate with the exact exponential per step.
  kSelectedWindows,
};

/// Limits of a physically plausible multi-position calibration (docs/noise.md
/// sec. 4). The fit always returns *some* K and b; on raw counts with a wrong or
/// missing raw conversion (e.g. gyro counts_per_si = 1) it returns nonsense that
/// looks like a calibration. Beyond an error limit CalibrateMultiPosition fails
/// (kBadInput, field = the raw-conversion option to fix); beyond a warning
/// limit, which a real unit can legitimately exceed, it adds a finding.
struct PlausibilityLimits {
  /// |sf| relative to the given counts_per_si: datasheet sensitivity tolerances
  /// are a few percent; a nominal start can be further off (imu_tk's xsens
  /// example: -24 %), so only a warning below `scale_factor_error`.
  double scale_factor_warn = 0.03;
  double scale_factor_error = 0.5;       ///< a factor 2 off: wrong unit or raw counts taken as SI
  /// |misalignment| angle of a sensitive axis, atan(K_ij / K_ii): triads are
  /// built to ~0.1-1 deg; a gyro triad expressed in the accelerometer frame can
  /// reach ~3 deg (imu_tk xsens: 3.07 deg), so warn above 2 deg, fail above 6 deg.
  double misalignment_warn_rad = 2.0 * kDegToRad;
  double misalignment_error_rad = 6.0 * kDegToRad;
  /// |b_g|: MEMS zero-rate offsets reach ~0.35 rad/s (20 deg/s); 1 rad/s = 57 deg/s is none.
  double gyro_bias_error_rad_per_s = 1.0;
  /// |calibrated, bias-compensated rate| averaged over a static pose: Earth rate
  /// (7.3e-5 rad/s) plus the bias change since the initial interval and noise.
  /// Warn above 0.01 rad/s (0.57 deg/s; imu_tk xsens with its calibration: up to
  /// 5.3e-3 rad/s), fail above 0.05 rad/s (2.9 deg/s).
  double gyro_static_rate_warn_rad_per_s = 0.01;
  double gyro_static_rate_error_rad_per_s = 0.05;
  /// |b_a| as a fraction of gravity: MEMS zero-g offsets are <~ 0.1 g.
  double acc_bias_warn_g = 0.1;
  double acc_bias_error_g = 0.5;
  /// | |calibrated mean specific force of a pose| - g | / g: the poses must be static at
  /// the local gravity (`gravity_mps2`).
  double acc_static_norm_warn = 0.01;
};

/// One plausibility finding (docs/noise.md sec. 4).
struct PlausibilityFinding {
  enum class Severity { kWarning, kError };
  Severity severity = Severity::kWarning;
  std::string sensor;    ///< "gyro" or "accel"
  std::string quantity;  ///< scale_factor, misalignment_rad, bias, static_rate_rad_per_s, static_norm
  std::string option;    ///< the option to check: gyro_raw.counts_per_si, acc_raw.counts_per_si, offset_counts, gravity_mps2
  std::vector<double> values;  ///< the offending values (SI; scale factor as a fraction)
  double limit = 0.0;
  std::string message;
};
const char* ToString(PlausibilityFinding::Severity s);  ///< "warning" / "error"
nlohmann::json ToJson(const PlausibilityFinding& f);

struct MultiPosOptions {
  double gravity_mps2 = 9.81744;       ///< local gravity magnitude (imu_tk example value)
  double init_static_duration_s = 50.0;
  int window = 101;                    ///< detector window (samples)
  int interval_n_samples = 100;        ///< samples taken from the centre of each interval
  int min_num_intervals = 12;
  int threshold_multiplier_min = 2;
  int threshold_multiplier_max = 10;
  bool acc_use_means = false;          ///< one residual per interval (mean) instead of per sample
  PoseSampleSelection acc_selection = PoseSampleSelection::kFirst;
  GyroCostDefinition gyro_cost = GyroCostDefinition::kImuTk;
  bool optimize_gyro_bias = false;
  /// Raw conversions used for the fit. counts_per_si <= 0 on an accelerometer
  /// axis: estimated by an axis-aligned ellipsoid fit. The gyro scale must be given.
  RawCountsConversion acc_raw;
  RawCountsConversion gyro_raw;
  /// Re-express the result with counts_per_si = the fitted scale rounded to
  /// 3 significant digits (keeps sf small); false keeps the given conversion.
  bool rescale_counts = false;
  PlausibilityLimits limits;
  /// true: an error-level finding fails the calibration (kBadInput, field =
  /// its option); false: it is kept as a finding and the result returned.
  bool fail_on_implausible = true;
  [[nodiscard]] bool IsValid(std::string* why) const;
};

struct PoseResidual {
  size_t begin = 0, end = 0;      ///< selected samples [begin, end)
  double t_begin_s = 0.0, t_end_s = 0.0;
  Vec3 mean_acc_mps2 = Vec3::Zero();   ///< compensated mean specific force
  double acc_rms_mps2 = 0.0;           ///< rms of g - |x| over the selected samples
  Vec3 gyro_residual = Vec3::Zero();   ///< to the next pose: R^T g_i - g_{i+1} (unit vectors); 0 for the last
};

/// The samples behind one gyro residual (indices into the series).
struct GyroPair {
  StaticInterval dir0, dir1;       ///< accelerometer samples averaged for g_i, g_{i+1}
  size_t k0 = 0, k1 = 0;           ///< rates integrated over [t_k0, t_k1]
};

struct MultiPosResult {
  sensor::ImuCalibration calibration;  ///< SI, relative to the raw conversions below
  RawCountsConversion acc_raw, gyro_raw;
  ImuTkTriad acc_imutk, gyro_imutk;    ///< the same result in imu_tk's form
  int threshold_multiplier = 0;
  double acc_cost = 0.0;   ///< 0.5 sum (g - |x|)^2, (m/s^2)^2 (imu_tk's printed residual)
  double gyro_cost = 0.0;  ///< 0.5 sum |R^T g_i - g_{i+1}|^2 (definition gyro_cost_definition)
  GyroCostDefinition gyro_cost_definition = GyroCostDefinition::kImuTk;
  std::vector<GyroPair> gyro_pairs;        ///< one per residual
  std::vector<StaticInterval> intervals;   ///< detected (chosen multiplier)
  std::vector<StaticInterval> selected;    ///< centred interval_n_samples of each usable interval
  std::vector<PoseResidual> poses;
  std::vector<std::pair<int, double>> cost_per_multiplier;  ///< (multiplier, acc cost) tried
  /// Plausibility of the result against MultiPosOptions::limits, evaluated in the
  /// given raw conversions (before any `rescale_counts` re-expression).
  std::vector<PlausibilityFinding> plausibility;
  std::vector<std::string> notes;
};

/// Acc and gyro series must share the time stamps (same length). Fails with
/// kBadInput (field = the raw-conversion option, message with the offending
/// values) on an implausible result unless `fail_on_implausible` is false.
Expected<MultiPosResult> CalibrateMultiPosition(const TriadSeries& acc, const TriadSeries& gyro,
                                                const MultiPosOptions& opt);

/// Costs of an imu_tk-form calibration on the selection of `sel` (the same
/// samples and pose pairs, the same gyro cost definition), for an
/// apples-to-apples comparison.
double AccCostImuTk(const TriadSeries& acc, const MultiPosResult& sel, const ImuTkTriad& acc_cal, double g_mps2);
double GyroCostImuTk(const TriadSeries& acc, const TriadSeries& gyro, const MultiPosResult& sel,
                     const ImuTkTriad& acc_cal, const ImuTkTriad& gyro_cal);

/// {"calibration": ToJson(ImuCalibration), "raw_counts": {...}} for the replay config.
nlohmann::json CalibrationFileJson(const MultiPosResult& r);

}  // namespace sinsid::noise
