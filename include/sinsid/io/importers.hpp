#pragma once
// Text importers of recorded drives and the KF-GINS exporter.
//
// Every importer routes each record through ImuRecordChecker / GnssEpochChecker
// and Reject() (validate.hpp): strict mode stops at the first bad record with an
// Error naming file, 1-based line and field; tolerant mode skips it and lists
// it in LoadReport::skipped. Structural problems (missing file, missing header,
// mismatched files, bad mapping) are errors in both modes. After parsing,
// nominal rates are the median rates and FindGaps() fills the report.
//
// Conventions of the produced Drive (drive.hpp): velocities ENU; sensor data
// stored in the sensor axes of the file, with DriveMetadata::q_b_s describing
// the mounting when those axes are not FRD (the data are never rotated).
//
// Formats (`Import` dispatch names):
//   "gnss-ins-sim": folder with time.csv, gyro-0.csv (deg/s), accel-0.csv
//       (m/s^2), gps_time.csv, gps-0.csv (lat, lon deg, alt m, vN vE vD m/s),
//       gps_visibility.csv. Epochs with visibility 0 are dropped (counted in
//       LoadReport::gnss_epochs_dropped_unavailable). GNSS sigmas from
//       FOLDER/truth/meta.json gps_err.stdp/stdv (N, E, D) when present.
//       Time base "sim". Rates (GyroSignal::kAngularRate_radps).
//   "kf-gins": IMU_FILE [GNSS_FILE]. IMU: 7 columns, GPS seconds of week,
//       dtheta x y z (rad), dvel x y z (m/s), FRD. GNSS: 7 columns (t, lat deg,
//       lon deg, h m, std N E D m) or 13 (+ vN vE vD m/s, std vN vE vD).
//       Time base "gpst_sow".
//   "rtklib-pos": RTKLIB solution (.pos) with lat/lon in degrees and GPST
//       date/time; with or without the velocity columns. t_ns = GPS time since
//       1980-01-06 (time base "gpst"). Height: h = H + LoadOptions::geoid_offset_m.
//   "csv": MAPPING.json DATA... — generic delimited text described by a JSON
//       mapping (schemas/csv-mapping.schema.json; see import_csv.cpp), with
//       optional RTKLIB .tag time mapping of a millisecond counter.
//   "comma2k19": SEGMENT_FOLDER (the folder holding processed_log/), NumPy
//       .npy files; IMU accelerometer + gyro_uncalibrated, u-blox live fixes.
#include <string>
#include <vector>

#include "sinsid/core/status.hpp"
#include "sinsid/io/drive.hpp"
#include "sinsid/io/validate.hpp"

namespace sinsid::io {

struct ImportResult {
  Drive drive;
  LoadReport report;
};

Expected<ImportResult> ImportGnssInsSim(const std::string& folder, const LoadOptions& opt);
/// `gnss_file` may be empty (IMU-only drive).
Expected<ImportResult> ImportKfGins(const std::string& imu_file, const std::string& gnss_file,
                                    const LoadOptions& opt);
/// GNSS-only drive.
Expected<ImportResult> ImportRtklibPos(const std::string& pos_file, const LoadOptions& opt);
/// `inputs`: one data file per stream of the mapping (a mapping object has one
/// stream, a mapping array one per element).
Expected<ImportResult> ImportCsv(const std::string& mapping_json, const std::vector<std::string>& inputs,
                                 const LoadOptions& opt);
/// comma2k19 segment folder (…/<route>/<segment>/ with processed_log/ and,
/// optionally, global_pose/ used to map the boot clock to GPS time).
Expected<ImportResult> ImportComma2k19(const std::string& segment_folder, const LoadOptions& opt);

/// Dispatch by format name: "gnss-ins-sim" (FOLDER), "kf-gins" (IMU [GNSS]),
/// "rtklib-pos" (POS), "csv" (MAPPING DATA...), "comma2k19" (FOLDER).
Expected<ImportResult> Import(const std::string& format, const std::vector<std::string>& inputs,
                              const LoadOptions& opt);
/// The format names Import() accepts.
std::vector<std::string> ImportFormats();

/// Writes PREFIX_imu.txt (and PREFIX_gnss.txt when the drive has GNSS) in the
/// KF-GINS text formats. Refuses to replace existing files unless `overwrite`.
///  - Time: seconds; for time base "gpst" (seconds since 1980-01-06) written as
///    GPS seconds of the week of the first sample (continuing past 604800 s
///    across a rollover); other bases are written as they are.
///  - IMU: increments are written as they are. Rates are converted to
///    increments with the trapezoid rule over (t_{k-1}, t_k]:
///    dtheta_k = (omega_{k-1} + omega_k) / 2 * (t_k - t_{k-1}), likewise dvel;
///    the first sample has no interval and is not written. KF-GINS expects
///    body (FRD) axes and has no mounting: the data are rotated by q_b_s on
///    export (v_b = q_b_s * v_s; exact for increments, a constant rotation).
///  - GNSS: 13 columns when every epoch has a velocity with known sigmas, else
///    7. An unknown position sigma (< 0) is an error: KF-GINS weights by it.
///  - Numbers use the shortest round-trip decimal form (std::to_chars), so an
///    import of an export reproduces every value (the deg<->rad conversion of
///    lat/lon costs at most an ulp or two).
Status ExportKfGins(const Drive& drive, const std::string& prefix, bool overwrite);

}  // namespace sinsid::io
