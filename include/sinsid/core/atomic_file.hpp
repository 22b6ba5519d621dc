#pragma once
// Durable whole-file writes: the bytes go to a temporary file in the same
// folder, are fsync'ed, and the file is renamed over the target (POSIX
// rename is atomic), then the folder is fsync'ed. A reader, or a process
// that restarts after a crash or kill -9, sees the old file or the complete
// new one, never a part.
#include <string>
#include <string_view>

#include "sinsid/core/status.hpp"

namespace sinsid::core {

/// Write `bytes` to `path` atomically and durably (see above). With
/// overwrite false an existing `path` is an error and nothing is written.
Status WriteFileAtomic(const std::string& path, std::string_view bytes, bool overwrite = true);

/// fsync an open file's data and the folder that holds `path` (for files
/// written by other means before a rename).
Status SyncFolderOf(const std::string& path);

}  // namespace sinsid::core
