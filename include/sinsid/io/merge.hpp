#pragma once
// Merging separately imported streams into one drive: the IMU of one import
// (e.g. `csv` with a mapping) and the GNSS of another (e.g. `rtklib-pos`),
// for recordings whose two sensors were logged to different files/formats.
#include <string>

#include "sinsid/core/status.hpp"
#include "sinsid/io/importers.hpp"

namespace sinsid::io {

/// `base` with the GNSS epochs of `gnss` (named `gnss_source` in errors and
/// notes). Both must be on the same time base (DriveMetadata::time_base, e.g.
/// "gpst") and overlap in time; `base` must hold IMU data and no GNSS, `gnss`
/// GNSS epochs. The GNSS rate comes from `gnss`; metadata of `base` is kept
/// (lever arm, mounting, timing); sources, skipped records and notes of both
/// are kept, and the gaps are found again on the merged drive. Errors are
/// kBadUsage naming `gnss_source`.
Expected<ImportResult> MergeGnss(ImportResult base, ImportResult gnss, const std::string& gnss_source,
                                 const LoadOptions& opt);

}  // namespace sinsid::io
