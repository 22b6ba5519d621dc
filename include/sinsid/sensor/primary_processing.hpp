#pragma once
// Primary processing of sensor signals ("Replay engine" issue §2; paper §2,
// list of primary-processing procedures): per-channel robust digital filter
// (predictive chi-square check, windowed chi-square / omega-square
// goodness-of-fit test, localization and counteraction of malfunctions,
// optional recurrent smoothing), calibration compensation with thermal terms,
// mounting rotation, and decimation from the raw rate to the navigation rate
// with coning and sculling terms formed at the raw rate.
// Equations and design notes: docs/primary-processing.md (cited as PP §n).
//
// Hot path: PrimaryProcessor::Push() does no heap allocation (the fault log
// is reserved to its cap at construction) and no virtual dispatch; the
// result is a deterministic function of the input sequence and the config.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/core/conventions.hpp"
#include "sinsid/core/status.hpp"
#include "sinsid/core/time.hpp"
#include "sinsid/ins/mechanization.hpp"
#include "sinsid/io/drive.hpp"
#include "sinsid/sensor/calibration.hpp"
#include "sinsid/sensor/statistics.hpp"

namespace sinsid::sensor {

/// Channels 0..5: gyro x, y, z, accel x, y, z (sensor axes s).
inline constexpr int kNumChannels = 6;
/// Channel index used in fault events that concern the whole IMU (time gaps).
inline constexpr uint8_t kImuChannel = 6;
/// "gyro_x", ..., "accel_z", "imu".
const char* ChannelName(int channel);

enum class FaultType : uint8_t {
  kSpike = 0,          ///< isolated large predictive residual (chi-square test)
  kStuck = 1,          ///< output constant (within tolerance) over >= min samples
  kDropout = 2,        ///< missing sample: time gap, status-invalid or non-finite value
  kSaturation = 3,     ///< value at the configured limit
  kStep = 4,           ///< persistent level change (CUSUM, or persistent outliers)
  kGoodnessOfFit = 5,  ///< window of residuals rejected by the chi2 / omega2 test
  kTimeOrder = 6,      ///< non-increasing time stamp (sample dropped)
};
inline constexpr int kNumFaultTypes = 7;
const char* FaultTypeName(FaultType t);

/// Configured reaction to a localized malfunction.
enum class Counteraction : uint8_t {
  kReplaceByPrediction,  ///< use the local predictor's value
  kHoldLastGood,         ///< exclude the sample: hold the last accepted value
  kFlagOnly,             ///< keep the value (replaced by the prediction only if non-finite)
};
/// What was done, as recorded in the fault log.
enum class FaultAction : uint8_t {
  kFlagged,               ///< logged only
  kReplacedByPrediction,
  kHeldLastGood,
  kPredictorReset,        ///< large step: predictor re-initialized at the new level
  kSampleDropped,         ///< whole record ignored (time order)
  kBridged,               ///< time gap: the increment spans the gap (PP §5.4)
};
const char* FaultActionName(FaultAction a);

enum class PredictorModel : uint8_t { kLocalLevel, kLocalTrend };
enum class SmootherStructure : uint8_t {
  kExponential,  ///< order 1: simple exponential; order 2: Brown's double exponential
  kKalman,       ///< steady-state Kalman: order 1 local level, order 2 local linear trend
};
enum class RateIntegration : uint8_t {
  kTrapezoid,    ///< dtheta = (omega_prev + omega) dt / 2
  kRectangular,  ///< dtheta = omega dt (sample at the end of the interval)
};
enum class ConingSculling : uint8_t {
  kNone,                 ///< plain sums (for a mechanization with its own corrections)
  kMultiSample,          ///< 0.5 sum alpha_{l-1} x dalpha_l, ... (PP §6, eq. 6.3 without 1/6 terms)
  kMultiSamplePrevious,  ///< Savage's form with the (1/6) previous-increment terms (PP §6, default)
};

/// Options of the primary processing. Every stage can be switched off. SI in
/// the struct; human units only in the JSON keys, converted on load (see
/// schemas/primary-processing.schema.json and PP §8 for the key list).
struct PrimaryProcessingConfig {
  struct Calibration {
    bool enabled = true;  ///< compensate bias, scale factor, misalignment, thermal terms
    /// K(T)^-1 and b(T) are re-evaluated when an axis temperature moved by
    /// more than this since the last evaluation (0: on every change).
    double temperature_update_threshold_degC = 0.05;
  } calibration;

  /// Master switch of the robust digital filter (all detectors below).
  bool robust_filter_enabled = true;

  struct Predictor {
    PredictorModel model = PredictorModel::kLocalTrend;
    double alpha = 0.1;    ///< level gain (alpha-beta filter; PP §3.1)
    double beta = 0.005;   ///< slope gain (local trend only); ~alpha^2/(2-alpha) is critically damped
    /// During a fault the predictor coasts; its slope is multiplied by this each sample.
    double slope_decay_during_fault = 0.9;
    int warmup_samples = 200;                ///< no predictive tests before this many accepted samples
    double noise_scale_time_constant_s = 1.0; ///< EWMA time constant of the robust noise scale
    double noise_scale_clip_sigma = 3.0;     ///< Huber clipping of squared residuals (PP §3.2)
    double gyro_noise_floor_radps = 1e-4 * kDegToRad;  ///< lower bound of the gyro residual scale (JSON: _deg_per_s)
    double accel_noise_floor_mps2 = 1e-5;      ///< lower bound of the accel residual scale
    // Both floors are raised to q / sqrt(12) (quantization noise) once a
    // channel's quantum q is known (PP §5.6); the goodness-of-fit test is
    // skipped while the residual scale is below one quantum.
  } predictor;

  struct Spike {
    bool enabled = true;
    double false_alarm_probability = 1e-6;   ///< per sample, chi-square(1) test (PP §3.3)
    int max_length_samples = 2;              ///< longer runs of outliers are a step
    Counteraction action = Counteraction::kReplaceByPrediction;
  } spike;

  /// A run of equal recorded values is stuck when it is at least min_samples
  /// long and implausible for the channel (PP §5.6): quantized noise repeats
  /// values, in runs whose length depends on noise / quantum. The channel's
  /// own mean run length m (EWMA over its last ~run_length_window_runs runs)
  /// gives a geometric tail with excess mean tail_factor (m - 1); a run of L
  /// is declared when that tail probability p^(L-1) < false_alarm_probability.
  /// Continuous data (m = 1) need only min_samples.
  struct Stuck {
    bool enabled = true;
    int min_samples = 20;
    /// Per constant run; 1 disables the plausibility test (every run of min_samples is stuck).
    double false_alarm_probability = 1e-6;
    double run_length_window_runs = 64.0;   ///< EWMA memory of the mean run length, in runs
    double run_length_tail_factor = 5.0;    ///< tail scale / mean excess run length (>= 1; PP §5.6)
    double gyro_tolerance_radps = 0.0;      ///< |y - y_ref| <= tol counts as equal (0: exact; JSON: _deg_per_s)
    double accel_tolerance_mps2 = 0.0;
    Counteraction action = Counteraction::kReplaceByPrediction;
  } stuck;

  struct Dropout {
    bool enabled = true;
    double gap_factor = 1.5;  ///< a step > gap_factor / raw rate is a gap
    Counteraction action = Counteraction::kReplaceByPrediction;  ///< for invalid / non-finite samples
  } dropout;

  struct Saturation {
    bool enabled = true;
    double gyro_limit_radps = 0.0;   ///< |omega| >= limit (1 - margin) is saturated; 0: no limit (JSON: _deg_per_s)
    double accel_limit_mps2 = 0.0;   ///< 0: no limit (JSON: accel_limit_g, standard g)
    double relative_margin = 1e-9;
    Counteraction action = Counteraction::kReplaceByPrediction;
  } saturation;

  struct Step {
    bool enabled = true;
    double cusum_drift_sigma = 0.5;      ///< k of the two-sided CUSUM on normalized residuals
    double cusum_threshold_sigma = 15.0; ///< h
    /// A step within this time after the last one on the channel continues
    /// its episode (one manoeuvre onset or sensor step: one event, PP §5.5):
    /// outliers then restart the predictor at once, without spike episodes.
    double merge_window_s = 0.5;
  } step;

  struct GoodnessOfFit {
    bool enabled = true;
    int window_samples = 1000;
    int bins = 32;                         ///< equiprobable under N(0,1), 2..64
    double false_alarm_probability = 1e-4; ///< per window, split equally over chi2 and omega2
  } gof;

  struct Smoothing {
    bool enabled = false;  ///< off by default: see PP §4 (smoothing delays navigation increments)
    SmootherStructure structure = SmootherStructure::kExponential;
    int order = 1;                   ///< 1 or 2
    double alpha = 0.05;             ///< exponential smoothing constant
    double q_over_r_level = 1e-3;    ///< Kalman: level process / measurement noise variance ratio
    double q_over_r_slope = 1e-7;    ///< Kalman order 2: slope process / measurement variance ratio
    bool apply_to_navigation = false;  ///< feed the smoothed signal to the decimation
  } smoothing;

  struct Decimation {
    /// Navigation rate. 0 = "auto" (JSON "auto", the default): decimate by
    /// n = max(1, round(nominal raw rate / 100 Hz)). A number must divide the
    /// nominal raw rate (ResolveImuRates): recorded clocks run off nominal
    /// (99.974 Hz after a time-tag stretch), so the nav epochs are every n-th
    /// sample, stamped with the measured times.
    double nav_rate_hz = 0.0;
    /// Relative distance of the measured median rate from its nominal rate
    /// within which the nominal rate is used (0.5 %).
    double nominal_rate_tolerance = 0.005;
    RateIntegration rate_integration = RateIntegration::kTrapezoid;
    ConingSculling coning_sculling = ConingSculling::kMultiSamplePrevious;
  } decimation;

  struct FaultLog {
    int64_t capacity = 10000;  ///< events beyond the cap are counted, not stored
  } fault_log;

  /// Checks ranges; on failure writes the offending key and reason to *why (may be null).
  bool IsValid(std::string* why) const;
};

/// Parse a config object; missing keys keep their defaults; errors name the
/// key (e.g. "spike.false_alarm_probability") and `where` is the file/context.
Expected<PrimaryProcessingConfig> PrimaryProcessingConfigFromJson(const nlohmann::json& j,
                                                                  const std::string& where);
/// The resolved config with edge units (echo of what was used).
nlohmann::json ToJson(const PrimaryProcessingConfig& c);

/// How the navigation rate follows from the recorded one (reported in summary.json).
struct ImuRateResolution {
  double measured_hz = 0.0;  ///< median rate of the records (or the drive's stated rate)
  double nominal_hz = 0.0;   ///< the rate the decimation counts in (= measured when none is near)
  int decimation = 1;        ///< raw samples per navigation epoch
  double nav_rate_hz = 0.0;  ///< nominal_hz / decimation
  bool auto_rate = false;    ///< decimation.nav_rate_hz was "auto"
};

/// Resolve the decimation: nominal raw rate = the whole number of Hz nearest
/// the measured rate when within decimation.nominal_rate_tolerance of it (else
/// the measured rate); with a stated nav rate, nominal = n * nav_rate_hz for the
/// integer n nearest measured / nav_rate_hz, which must lie within the
/// tolerance. Error (field decimation.nav_rate_hz) names the measured rate and
/// the nearest rates that would work.
Expected<ImuRateResolution> ResolveImuRates(double measured_hz, const PrimaryProcessingConfig::Decimation& d);

/// Properties of the recorded stream (from the drive, not from the user config).
struct ImuStreamInfo {
  io::GyroSignal gyro_signal = io::GyroSignal::kAngularRate_radps;
  io::AccelSignal accel_signal = io::AccelSignal::kSpecificForce_mps2;
  double raw_rate_hz = 0.0;       ///< nominal raw sample rate
  Quat q_b_s = Quat::Identity();  ///< mounting, v_b = q_b_s * v_s
  /// From a drive: meta.imu_rate_hz, or the median rate of the records when it is 0.
  static ImuStreamInfo FromDrive(const io::Drive& drive);
};

struct FaultEvent {
  TimeNs t_ns = 0;              ///< time of the first affected sample
  int64_t sample_index = 0;     ///< index (0-based, in Push order) of the first affected sample
  int64_t duration_samples = 1; ///< affected samples (updated while the episode lasts)
  uint8_t channel = 0;          ///< 0..5 (ChannelName) or kImuChannel
  FaultType type = FaultType::kSpike;
  FaultAction action = FaultAction::kFlagged;
  double statistic = 0.0;       ///< test statistic at detection (see PP §5 per type)
  double threshold = 0.0;       ///< its threshold
};

struct FaultCounts {
  std::array<int64_t, kNumFaultTypes> episodes{};  ///< detections per type
  std::array<int64_t, kNumFaultTypes> samples{};   ///< affected samples per type
  std::array<std::array<int64_t, kNumFaultTypes>, kNumChannels + 1> episodes_by_channel{};
  int64_t not_logged = 0;  ///< detections beyond the log capacity
  [[nodiscard]] int64_t total_episodes() const;
};

/// One navigation-rate interval (t_prev, t] in the body frame.
struct NavIncrement {
  /// Compensated increment for a first-order update: dtheta_b_rad is the
  /// rotation vector phi of b(t) w.r.t. b(t_prev) (alpha + coning), dv_b_mps is
  /// the specific-force velocity increment resolved in b(t_prev)
  /// (v + rotation compensation + sculling), PP eq. (6.4). With
  /// ConingSculling::kNone they are the plain sums.
  ins::ImuIncrement increment;
  Vec3 sum_dtheta_b_rad = Vec3::Zero();  ///< alpha_m: plain sum of raw angle increments
  Vec3 sum_dv_b_mps = Vec3::Zero();      ///< v_m: plain sum of raw velocity increments
  Vec3 coning_b_rad = Vec3::Zero();      ///< beta_m
  Vec3 rotation_b_mps = Vec3::Zero();    ///< 0.5 alpha_m x v_m + (1/6) alpha_m x (alpha_m x v_m)
  Vec3 sculling_b_mps = Vec3::Zero();    ///< dv_scul_m
  uint32_t raw_samples = 0;              ///< raw sub-intervals summed
  uint32_t faulty_samples = 0;           ///< raw samples with any channel replaced/held/flagged
  uint8_t fault_channel_mask = 0;        ///< bit c: channel c faulty in the interval
  bool contains_gap = false;             ///< a time gap was bridged in the interval
};

/// Per-raw-sample diagnostic output (Figs. 8-9 of the paper: raw and smoothed
/// signals), sensor frame, rate-equivalent units (rad/s, m/s^2).
struct RawSampleDiagnostic {
  TimeNs t_ns = 0;
  int64_t sample_index = -1;
  std::array<double, kNumChannels> raw{};        ///< as recorded, divided by dt for increments
  std::array<double, kNumChannels> predicted{};  ///< local predictor
  std::array<double, kNumChannels> cleaned{};    ///< after counteraction
  std::array<double, kNumChannels> smoothed{};   ///< recurrent smoother (= cleaned when off)
  std::array<double, kNumChannels> z{};          ///< normalized predictive residual
  std::array<int8_t, kNumChannels> fault{};      ///< FaultType of the sample, -1 none
};

/// A raw record after the first stage of Push() (time checks, robust
/// digital filter, smoother): what the second stage (temperature
/// compensation update, calibration and mounting, integration, decimation)
/// takes. Sensor frame, rate-equivalent units.
struct CleanSample {
  TimeNs t_ns = 0;
  double dt_s = 0.0;                               ///< since the previous record kept (nominal for the first)
  std::array<double, kNumChannels> nav_in{};       ///< cleaned, or smoothed with smoothing.apply_to_navigation
  const io::ImuTemperature* temperature = nullptr; ///< as given to Clean(): must outlive Integrate()
  uint8_t fault_mask = 0;                          ///< bit c: channel c replaced/held/flagged
  bool gap = false;                                ///< a time gap before this record
  bool first = false;                              ///< the first record kept: it only initializes
  /// The record went through the robust filter unchanged (the fast path of
  /// PP §9: every channel accepted, nav_in = the record's rate equivalents),
  /// no gap, not the first: PassThrough() rebuilds this sample from the record.
  bool passed_through = false;
};

namespace internal {
struct PrimaryState;  // src/sensor/pp/state.hpp: parameters and state of every stage
/// Owning pointer to the stage state with value semantics (a copy is a deep
/// copy), so that PrimaryProcessor keeps its implicit copy and move. The
/// state lives with its stage in src/sensor/pp/ (PP §9); it is allocated
/// once at construction, never in Push().
class PrimaryStatePtr {
 public:
  PrimaryStatePtr();
  ~PrimaryStatePtr();
  PrimaryStatePtr(const PrimaryStatePtr& o);
  PrimaryStatePtr(PrimaryStatePtr&& o) noexcept : p_(o.p_) { o.p_ = nullptr; }
  PrimaryStatePtr& operator=(const PrimaryStatePtr& o);
  PrimaryStatePtr& operator=(PrimaryStatePtr&& o) noexcept;
  PrimaryState* operator->() const { return p_; }
  PrimaryState& operator*() const { return *p_; }

 private:
  PrimaryState* p_ = nullptr;
};
}  // namespace internal

class PrimaryProcessor {
 public:
  /// Validates the config against the stream (integer decimation factor,
  /// raw rate > 0); errors name the config key.
  static Expected<PrimaryProcessor> Create(const PrimaryProcessingConfig& config,
                                           const ImuStreamInfo& stream,
                                           const ImuCalibration& calibration);

  /// Process one raw record. `temperature` may be null (the last temperatures
  /// are kept; initially the calibration's reference temperatures); `status`
  /// holds io::ImuStatusBits. Returns true and fills *out when a
  /// navigation-rate interval is complete. The first record only initializes
  /// (its increment covers an unknown interval).
  bool Push(const io::ImuRecord& record, const io::ImuTemperature* temperature, uint16_t status,
            NavIncrement* out);
  /// Push() in its two stages, for running them on two threads: Clean() is
  /// the first (false: the record is dropped, it goes no further), then
  /// Integrate() of what it wrote, in the same order, is the second. Clean()
  /// and Integrate() touch disjoint state (the second stage owns the
  /// compensation and decimation state), so one thread may call Clean() while
  /// another calls Integrate() of an earlier sample. Clean() then
  /// Integrate() gives the bits of Push().
  bool Clean(const io::ImuRecord& record, const io::ImuTemperature* temperature, uint16_t status, CleanSample* out);
  bool Integrate(const CleanSample& sample, NavIncrement* out);
  /// What Clean() writes for a record it passes through unchanged
  /// (CleanSample::passed_through), given the
  /// time of the previous record kept. Reads only the stream properties: it
  /// may run on the thread of Integrate().
  void PassThrough(const io::ImuRecord& record, const io::ImuTemperature* temperature, TimeNs t_prev_ns,
                   CleanSample* out) const;
  /// Integrate() of the sample PassThrough() builds, in one call (the sample
  /// stays in registers).
  bool IntegratePassThrough(const io::ImuRecord& record, const io::ImuTemperature* temperature, TimeNs t_prev_ns,
                            NavIncrement* out);
  /// Emit the partial interval accumulated since the last output, if any.
  bool Flush(NavIncrement* out);
  /// Back to the state after Create (log and counts cleared; no reallocation).
  void Reset();
  /// Replace the calibration (e.g. between identification iterations); call Reset() too.
  void SetCalibration(const ImuCalibration& calibration);

  /// Whole series: Reset(), Push every record, Flush; `out` is cleared and reserved.
  /// Returns an error when temperature/status sizes do not match the records.
  Status ProcessSeries(const io::ImuSeries& series, std::vector<NavIncrement>* out);

  [[nodiscard]] const std::vector<FaultEvent>& fault_log() const;
  [[nodiscard]] const FaultCounts& fault_counts() const;
  [[nodiscard]] const RawSampleDiagnostic& last_sample() const { return diag_; }
  [[nodiscard]] const PrimaryProcessingConfig& config() const { return cfg_; }
  [[nodiscard]] int decimation_factor() const { return rates_.decimation; }
  [[nodiscard]] const ImuRateResolution& rates() const { return rates_; }
  /// chi-square(1) threshold on z^2 of the spike test, and the GoF thresholds.
  [[nodiscard]] double spike_threshold_z2() const;
  [[nodiscard]] double gof_chi2_threshold() const;
  [[nodiscard]] double gof_omega2_threshold() const;

 private:
  // The stages are in src/sensor/pp/, one file each (predictor, spike, stuck,
  // quantum, step, goodness_of_fit, saturation, dropout, fault_log,
  // smoothing, compensation, decimation); this class runs them in the order
  // of PP §1 (src/sensor/primary_processing.cpp).
  PrimaryProcessor() = default;
  void Init();
  double FilterChannel(int c, double y, double u, bool invalid, bool gap, TimeNs t_ns,
                       int64_t index, double* predicted, int8_t* fault);
  bool FilterFast(const double* y, const double* u, TimeNs t_ns, int64_t index);
  bool FilterOffFast(const double* u);
  void UpdateFastReady();
  bool CleanImpl(const io::ImuRecord& r, const io::ImuTemperature* temperature, uint16_t status, CleanSample* out);
  void UpdateTemperatureImpl(const io::ImuTemperature* temperature);
  bool IntegrateImpl(const CleanSample& s, NavIncrement* out);
  bool IntegrateImpl(const std::array<Eigen::Array2d, 3>& u, TimeNs t_ns, double dt_s,
                     const io::ImuTemperature* temperature, uint8_t fault_mask, bool gap, bool first,
                     NavIncrement* out);
  /// The first stage's output for the second: smoothed or cleaned (PP §4).
  [[nodiscard]] const std::array<double, kNumChannels>& NavInput() const {
    return cfg_.smoothing.enabled && cfg_.smoothing.apply_to_navigation ? diag_.smoothed : diag_.cleaned;
  }
  std::array<Eigen::Array2d, 3> PassThroughImpl(const io::ImuRecord& r, TimeNs t_prev_ns, double* dt_s) const;

  PrimaryProcessingConfig cfg_;
  ImuStreamInfo stream_;
  ImuCalibration calibration_;
  ImuRateResolution rates_;

  internal::PrimaryStatePtr s_;  // parameters and state of the stages

  // Per-sample bookkeeping of the first stage, on its own cache lines: the
  // second stage (Integrate) may run on another thread and reads the
  // members above.
  alignas(64) bool fast_ready_ = false;   // every channel initialized (and past the predictor's fast_min_accepted with the filter on)
  bool fast_clean_ = false;   // diag_.fault, outlier_run, open_type/event hold their no-fault values
  bool has_prev_ = false;     // first stage: a record was kept
  TimeNs t_prev_ns_ = 0;      // first stage: time of the last record kept
  int64_t sample_index_ = 0;
  TimeNs inv_dt_ns_ = 0;      // dt_ns of the cached 1/dt
  double inv_dt_ = 0.0;
  TimeNs u_scale_dt_ns_ = 0;  // dt_ns of u_scale_
  alignas(16) std::array<double, kNumChannels> u_scale_{};  // u = y * u_scale_: 1/dt for increments, else 1
  RawSampleDiagnostic diag_;
};

}  // namespace sinsid::sensor
