#pragma once
// The replay engine: one deterministic pass of a recorded drive through the
// SINS software (paper Fig. 1): primary processing -> coarse + fine alignment
// (timing diagram) -> mechanization -> closed-loop error-state Kalman filter
// with GNSS aiding, programmed outages -> residuals and circular errors.
//
// Replay() is a pure function of (drive, config): no global state, safe to call
// concurrently on distinct or shared (const) drives from several threads.
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/core/status.hpp"
#include "sinsid/filter/config.hpp"
#include "sinsid/filter/eskf.hpp"
#include "sinsid/ins/mechanization.hpp"
#include "sinsid/io/drive.hpp"
#include "sinsid/sensor/calibration.hpp"
#include "sinsid/sensor/primary_processing.hpp"

namespace sinsid::replay {

/// A window in which GNSS is withheld from the filter (still used to score).
struct OutageWindow {
  double start_s = 0.0;   ///< drive time base
  double length_s = 0.0;
};

/// How the replay finds its initial attitude (docs/replay.md, alignment).
enum class AlignmentMethod {
  kStatic,    ///< coarse (levelling + gyrocompassing) + fine alignment at rest, per the timing diagram
  kInMotion,  ///< from GNSS velocity: tilt from the specific force, heading from the course
  kAuto,      ///< static when the coarse window is at rest and the gyros resolve Earth rate, else in motion
};

struct ReplayConfig {
  /// IMU grade preset applied before the config's own keys ("" = none, the
  /// navigation-grade defaults; replay/preset.hpp). JSON "preset".
  std::string preset;
  sensor::ImuCalibration calibration;             ///< factory calibration (sensor frame)
  sensor::PrimaryProcessingConfig primary;        ///< robust filter, smoothing, decimation
  filter::EskfConfig filter;                      ///< error-state KF (alpha, sigma, gates...)
  /// Error-state size: 15 (base), 21 (+ scale factors), 33 (+ misalignments),
  /// 36 (+ lever arm).
  int states = 15;
  /// Mechanization frame: "enu" or "wander_azimuth".
  bool wander_azimuth = false;
  /// Timing diagram override (seconds on the drive time base); negative: use
  /// the drive's DriveMetadata::timing, else the first `default_coarse_s`.
  double coarse_start_s = -1, fine_start_s = -1, navigation_start_s = -1;
  double default_coarse_s = 60.0;
  bool fine_alignment = true;
  /// JSON alignment.method: "static" (default), "in_motion", "auto".
  AlignmentMethod alignment_method = AlignmentMethod::kStatic;
  /// In motion: horizontal GNSS speed at which the course defines the heading.
  double in_motion_min_speed_mps = 5.0;
  /// In motion: shortest GNSS interval whose velocity difference gives the
  /// acceleration (the tilt sigma falls as sqrt(2) sigma_v / (T g)).
  double in_motion_window_s = 1.0;
  /// In motion: 1-sigma of the angle between the velocity and body x (sideslip, crab, mounting).
  double in_motion_sideslip_sigma_rad = 2.0 * kDegToRad;
  /// In motion: heading search (JSON alignment.heading_search), for a course
  /// that is not the heading (undeclared mounting yaw, reversing, crab). The
  /// in-motion attitude fixes the specific force f_n = R_n_b f_b; every
  /// rotation about f_n keeps that, so the unknown heading is a one-parameter
  /// family. A Gaussian-sum bank of heading_hypotheses navigation filters,
  /// rotated by 2 pi i / n about f_n (heading 1-sigma pi / n each), runs on
  /// the GNSS for heading_search_s; each weight is multiplied by the
  /// innovation likelihood N(nu; 0, S) of every fix. Hypothesis 0 (the
  /// course) has prior weight heading_course_prior, the others share the rest.
  /// Navigation then starts at the alignment epoch from the most probable one
  /// (from the course's own sigma when it is hypothesis 0: the replay is then
  /// the same as without the search; else with heading sigma pi / n).
  bool heading_search = true;
  int heading_hypotheses = 12;
  double heading_search_s = 60.0;
  double heading_course_prior = 0.5;
  /// Held heading hypothesis (not JSON; -1: search): navigation starts from
  /// hypothesis i without running the bank, exactly as a search that chose i.
  /// The identification searches once at the start configuration and holds
  /// the choice, so that no evaluation's objective jumps with it.
  int forced_heading_hypothesis = -1;
  /// Auto: gyrocompass only when its heading sigma, sqrt(sigma_drift^2 +
  /// ARW^2 / T_fine) / (Omega_ie cos lat), is below this; and only at rest.
  double auto_max_gyrocompass_heading_sigma_rad = 3.0 * kDegToRad;
  /// Auto: at rest = GNSS horizontal speed below this at every fix of the
  /// coarse window, and f_b, omega_ib_b standard deviations below the next two.
  double auto_static_speed_mps = 0.5;
  double auto_static_f_std_mps2 = 0.5;
  double auto_static_omega_std_radps = 2.0 * kDegToRad;
  /// Land-vehicle aiding for low-grade IMUs, off by default (JSON aiding.zupt,
  /// aiding.nhc). ZUPT: at every window_s block whose per-axis standard
  /// deviations of f_b and omega_ib_b stay below the thresholds, v_n = 0 with
  /// sigma. NHC (cars): at rate_hz above min_speed_mps, the body lateral and
  /// vertical velocity are 0 with sigma (applied at the IMU: the sigma must
  /// cover omega x lever of the IMU from the rear axle).
  bool zupt = false;
  double zupt_sigma_mps = 0.02, zupt_window_s = 1.0, zupt_f_std_mps2 = 0.05;
  double zupt_omega_std_radps = 0.5 * kDegToRad;
  bool nhc = false;
  double nhc_sigma_mps = 0.1, nhc_rate_hz = 10.0, nhc_min_speed_mps = 1.0;
  std::vector<OutageWindow> outages;
  /// Programmed outages: one of length_s every period_s, the first starting
  /// period_s after the start of navigation (0: none).
  double outage_every_period_s = 0.0, outage_every_length_s = 0.0;
  /// nav.csv rows per second (every navigation epoch when <= 0).
  double nav_output_rate_hz = 10.0;
  /// Also run the Rauch-Tung-Striebel smoother over the navigation filter and
  /// write its solution (nav_smoothed.csv, JSON output.smoothed). Memory: the
  /// filter's Phi, P_k|k-1, P_k|k per covariance step (15 states at 10 Hz:
  /// ~195 MB per hour; 33 states ~940 MB).
  bool output_smoothed = false;
  /// false: skip the nav rows and sensor-estimate rows (identification only
  /// needs innovations and outage samples; saves memory traffic per call).
  bool record_series = true;
  /// IMU-GNSS time offset: a fix stamped t on the drive's time base was taken
  /// at IMU time t + gnss_time_offset_s (JSON timing.gnss_time_offset_s).
  double gnss_time_offset_s = 0.0;
  /// GNSS antenna lever arm (body axes, m) replacing DriveMetadata::lever_arm_b_m
  /// when lever_arm_override is set (JSON gnss_lever_arm_b_m).
  bool lever_arm_override = false;
  Vec3 lever_arm_b_m = Vec3::Zero();
  /// Frozen robust-gate decisions (not JSON): element 2 e + k (k 0 position,
  /// 1 velocity) is the filter::UpdateOutcome forced on GNSS epoch e, -1 =
  /// decide as usual. Identification differentiates with the gate frozen.
  std::shared_ptr<const std::vector<int8_t>> forced_gate;

  bool IsValid(std::string* why) const;
};

Expected<ReplayConfig> ReplayConfigFromJson(const nlohmann::json& j, const std::string& where);
nlohmann::json ToJson(const ReplayConfig& c);

/// One output row of nav.csv.
struct NavRow {
  double t_s, lat_deg, lon_deg, h_m, ve_mps, vn_mps, vu_mps, heading_deg, pitch_deg, roll_deg;
};
/// Sensor-error estimates with 1-sigma (Figs. 10-13), sensor axes: once per
/// fine-alignment step (1 Hz, Eqs. 4, 6) and at each GNSS epoch in navigation.
struct SensorEstimateRow {
  double t_s;
  Vec3 gyro_drift_deg_per_h, gyro_drift_sigma_deg_per_h;
  Vec3 accel_bias_ug, accel_bias_sigma_ug;
  int navigation = 1;  ///< 0: fine alignment, 1: navigation filter
};
struct InnovationRow {
  double t_s;
  int kind;  ///< 0 position (m), 1 velocity (m/s)
  int outcome;  ///< filter::UpdateOutcome
  Vec3 nu;  ///< GNSS minus INS, ENU
  Vec3 normalized;  ///< nu_i / sqrt(S_ii)
  double d2;
  int epoch = -1;   ///< index of the GNSS epoch in Drive::gnss
  Vec3 whitened = Vec3::Zero();  ///< L^-1 nu with S = L L' (before inflation): d2 = |whitened|^2
  Mat3 S = Mat3::Zero();         ///< innovation covariance H P H' + R (before inflation)
  double log_det_S = 0.0;        ///< ln det S
};
/// INS minus GNSS at one withheld GNSS epoch inside an outage window.
struct OutageSample {
  int outage = 0;   ///< index into ReplayResult::outages
  int epoch = 0;    ///< index of the GNSS epoch in Drive::gnss
  double t_s = 0;
  Vec3 position_error_enu_m = Vec3::Zero();   ///< INS (antenna) minus GNSS, local ENU metres
  bool has_velocity = false;
  Vec3 velocity_error_enu_mps = Vec3::Zero(); ///< INS minus GNSS
};
struct OutageResult {
  double start_s = 0, length_s = 0;
  double end_circular_error_m = 0, max_circular_error_m = 0;  ///< INS (antenna) minus GNSS
  double truth_end_circular_error_m = -1, truth_max_circular_error_m = -1;  ///< INS minus truth; -1: no truth
  Vec3 end_velocity_error_enu_mps = Vec3::Zero();  ///< INS minus GNSS
  Vec3 end_position_error_enu_m = Vec3::Zero();    ///< INS (antenna) minus GNSS
  int gnss_epochs = 0;
};
struct AlignmentResult {
  std::string method = "static";  ///< "static" or "in_motion": what ran
  std::string method_reason;      ///< why (auto), or "configured"
  double coarse_heading_deg = 0, coarse_pitch_deg = 0, coarse_roll_deg = 0;
  double heading_deg = 0, pitch_deg = 0, roll_deg = 0;  ///< after fine alignment
  /// The alignment's own 1-sigma at navigation start (from its covariance:
  /// heading from the Up error, roll / pitch from the tilt in body x / y).
  double heading_sigma_deg = 0, pitch_sigma_deg = 0, roll_sigma_deg = 0;
  Vec3 gyro_drift_deg_per_h = Vec3::Zero();
  Vec3 accel_bias_ug = Vec3::Zero();
  double navigation_start_s = 0;
  /// Alignment minus truth at navigation start (when the reference has attitude).
  bool has_truth = false;
  double heading_error_arcmin = 0, pitch_error_arcsec = 0, roll_error_arcsec = 0;
  /// In-motion heading search (ReplayConfig::heading_search), when it ran.
  struct HeadingSearch {
    bool ran = false;
    bool held = false;                   ///< forced_heading_hypothesis: no bank ran
    double window_s = 0;                 ///< GNSS time the bank used
    int fixes = 0;                       ///< GNSS epochs it weighed
    int chosen = 0;                      ///< hypothesis navigation started from
    double chosen_offset_deg = 0;        ///< its rotation about f_n from the course attitude
    std::vector<double> offset_deg;      ///< per hypothesis
    std::vector<double> posterior;       ///< per hypothesis, sums to 1
  } heading_search;
};

struct ReplayResult {
  std::vector<NavRow> nav;
  std::vector<SensorEstimateRow> sensor_estimates;
  std::vector<InnovationRow> innovations;
  std::vector<OutageResult> outages;
  std::vector<OutageSample> outage_samples;  ///< every withheld epoch, in time order
  std::vector<sensor::FaultEvent> faults;
  sensor::FaultCounts fault_counts;
  filter::FilterStats filter_stats;
  AlignmentResult alignment;
  sensor::ImuRateResolution imu_rate;  ///< measured / nominal IMU rate, decimation
  int64_t zupt_updates = 0, nhc_updates = 0;  ///< applied land-vehicle updates (also in filter_stats)
  /// Innovation likelihood: sum of nu' S^-1 nu + ln det S over applied GNSS updates.
  double innovation_objective = 0.0;
  double rms_position_innovation_m = 0.0, rms_velocity_innovation_mps = 0.0;
  double outage_ds_rms_m = 0.0, outage_ds_max_m = 0.0;   ///< end-of-outage dS RMS, max dS (vs GNSS)
  double truth_outage_ds_rms_m = -1, truth_outage_ds_max_m = -1;  ///< the same against truth
  double truth_horizontal_rms_m = -1;  ///< INS minus truth over all navigation epochs
  /// RTS-smoothed solution (ReplayConfig::output_smoothed), rows at the nav.csv
  /// rate, and its scores against truth: horizontal RMS at those rows, and the
  /// largest horizontal error inside the outage windows (every covariance step).
  std::vector<NavRow> nav_smoothed;
  double truth_smoothed_horizontal_rms_m = -1, truth_smoothed_outage_max_m = -1;
  int64_t nav_epochs = 0;
};

/// A reference trajectory of the IMU (simulator truth), sorted by time.
struct ReferenceTrajectory {
  std::vector<TimeNs> t_ns;
  std::vector<io::GeodeticPosition> position;
  std::vector<Vec3> v_enu_mps;
  std::vector<Quat> q_n_b;  ///< optional (empty or same size): scores the alignment
};

/// Run one replay. Errors: invalid config (names the key), drive without IMU
/// data or without a position for alignment, numerical failure.
/// `reference` (optional) adds INS-minus-truth scores to every outage and
/// truth_* metrics; it does not influence the navigation solution.
Expected<ReplayResult> Replay(const io::Drive& drive, const ReplayConfig& config,
                              const ReferenceTrajectory* reference = nullptr);

/// What primary processing made of a drive under one configuration: the
/// navigation-rate increments (64 bytes each) and the fault log. A replay
/// that differs only downstream (the filter's noise model, Gauss-Markov
/// parameters, GNSS options) can start from it.
struct PrimaryOutput {
  std::vector<ins::ImuIncrement> increments;
  std::vector<sensor::FaultEvent> faults;
  sensor::FaultCounts fault_counts;
};
/// Everything primary processing reads of a config (config.primary and
/// config.calibration, as JSON text; the drive is the other input): replays
/// of one drive with equal keys have equal PrimaryOutputs.
std::string PrimaryKey(const ReplayConfig& config);

/// How a replay runs, never what it computes: the result is bit-identical
/// for every choice (tests/replay/test_replay.cpp PrimaryThreadGivesTheSameBits,
/// PrimaryOutputReplaysGiveTheSameBits).
struct ReplayExecution {
  /// Primary processing on a second thread, ahead of the navigation: the
  /// increments go through a buffer of the drive's navigation epochs
  /// (64 bytes each). For a single replay on a free core (the CLI); an
  /// identification already runs one replay per core.
  bool primary_thread = false;
  /// The primary output of an earlier replay of the same drive with the same
  /// PrimaryKey: used instead of running primary processing.
  const PrimaryOutput* primary_in = nullptr;
  /// When set (and primary_in is not), receives this replay's primary output
  /// (complete only when the replay succeeds).
  PrimaryOutput* primary_out = nullptr;
};
Expected<ReplayResult> Replay(const io::Drive& drive, const ReplayConfig& config, const ReferenceTrajectory* reference,
                              const ReplayExecution& execution);

/// Write nav.csv, sensor_estimates.csv, innovations.csv, faults.csv,
/// summary.json and config.resolved.json into `dir` (created; existing files
/// are replaced only with `overwrite`).
Status WriteReplayOutputs(const ReplayResult& r, const ReplayConfig& cfg, const io::Drive& drive,
                          const std::string& dir, bool overwrite, double wall_time_s);

}  // namespace sinsid::replay
