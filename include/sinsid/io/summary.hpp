#pragma once
// What `sinsid info` prints: counts, rates, spans, gaps, GNSS outages, metadata.
#include <nlohmann/json.hpp>

#include "sinsid/io/drive.hpp"
#include "sinsid/io/validate.hpp"

namespace sinsid::io {

struct DriveSummary {
  size_t imu_records = 0;
  size_t gnss_epochs = 0;
  double imu_rate_hz = 0.0;       ///< median
  double gnss_rate_hz = 0.0;      ///< median
  TimeNs t_first_ns = 0, t_last_ns = 0;
  std::vector<TimeGap> imu_gaps;
  std::vector<TimeGap> gnss_outages;  ///< GNSS gaps (no fix stored)
  size_t gnss_with_velocity = 0;
  bool has_temperature = false;
  bool has_status = false;
  size_t imu_status_flagged = 0;
};

DriveSummary Summarize(const Drive& drive, const LoadOptions& opt = {});
nlohmann::json SummaryToJson(const Drive& drive, const DriveSummary& s);

/// SHA-256 over the drive's samples and metadata (provenance of replays):
/// drive.content_sha256 when set (stored by the drive file), else computed
/// (about 0.6 ns per byte: 0.13 s for a 222 MB drive).
std::string DriveContentSha256(const Drive& drive);
/// The same digest, always computed from the samples and metadata.
std::string ComputeDriveContentSha256(const Drive& drive);
/// The same with `meta` in place of drive.meta (WriteDriveFile: the metadata
/// as a reader will get it back, e.g. a latitude through degrees).
std::string ComputeDriveContentSha256(const Drive& drive, const DriveMetadata& meta);
/// drive.content_sha256 (when set) against the digest of the samples: for a
/// drive file from someone else (a service upload), whose header digest is
/// covered only by a checksum. Error names `where` and the field.
Status VerifyContentSha256(const Drive& drive, const std::string& where);

}  // namespace sinsid::io
