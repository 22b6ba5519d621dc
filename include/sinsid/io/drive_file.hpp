#pragma once
// Native binary drive format (.sdrv), version 1, little-endian:
//
//   magic "SINSIDRV" | u32 version | u32 header_json_bytes | header JSON |
//   section* | "END     " u64 xxh3(header JSON + section checksums)
//   (header JSON padded with spaces so that sections start 8-byte aligned)
//   section: char[8] tag | u64 count | u64 bytes | payload | zero pad to 8 | u64 xxh3(payload)
//
// Sections: "IMU_REC " (ImuRecord array, 56 B each), "IMU_TMP " (ImuTemperature, 24 B),
// "IMU_STA " (uint16 status), "GNSS_EP " (GnssEpoch as fixed 112-byte records).
// The header JSON holds the DriveMetadata and the signal representations.
// Reading is one bulk read per section into the final vectors (no parsing).
#include <string>

#include "sinsid/core/status.hpp"
#include "sinsid/io/drive.hpp"
#include "sinsid/io/validate.hpp"

#include <nlohmann/json.hpp>

namespace sinsid::io {

inline constexpr uint32_t kDriveFileVersion = 1;

/// Write `drive` to `path`. Refuses to replace an existing file unless
/// `overwrite` (nothing the user wrote is overwritten without being asked).
Status WriteDriveFile(const Drive& drive, const std::string& path, bool overwrite);

/// Read and check (checksums, sizes, then ValidateDrive). Errors name the
/// file and the section or record.
Expected<Drive> ReadDriveFile(const std::string& path, const LoadOptions& opt = {});

/// Metadata <-> JSON (also used by `sinsid info --json`).
nlohmann::json MetadataToJson(const DriveMetadata& m);
Expected<DriveMetadata> MetadataFromJson(const nlohmann::json& j, const std::string& where);

}  // namespace sinsid::io
