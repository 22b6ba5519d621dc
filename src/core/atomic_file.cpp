// Durable whole-file writes (include/sinsid/core/atomic_file.hpp).
#include "sinsid/core/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>

namespace sinsid::core {
namespace {

// Unique per process and call: two threads writing the same target never
// share a temporary file.
std::string TempName(const std::string& path) {
  static std::atomic<unsigned long> counter{0};
  return path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter.fetch_add(1));
}

}  // namespace

Status SyncFolderOf(const std::string& path) {
  std::filesystem::path dir = std::filesystem::path(path).parent_path();
  if (dir.empty()) dir = ".";
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return IoError(dir.string(), std::string("cannot open folder: ") + std::strerror(errno));
  const int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0) return IoError(dir.string(), std::string("fsync failed: ") + std::strerror(errno));
  return {};
}

Status WriteFileAtomic(const std::string& path, std::string_view bytes, bool overwrite) {
  if (!overwrite && std::filesystem::exists(path)) return IoError(path, "exists (use --force to replace)");
  const std::string tmp = TempName(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return IoError(tmp, std::string("cannot create: ") + std::strerror(errno));
  const char* p = bytes.data();
  size_t left = bytes.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = std::strerror(errno);
      ::close(fd);
      ::unlink(tmp.c_str());
      return IoError(path, "write failed: " + why);
    }
    p += n;
    left -= static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    const std::string why = std::strerror(errno);
    ::unlink(tmp.c_str());
    return IoError(path, "fsync failed: " + why);
  }
  if (!overwrite) {
    // link() fails when the target exists: no window in which a concurrent
    // writer's file would be replaced.
    if (::link(tmp.c_str(), path.c_str()) != 0) {
      const std::string why = std::strerror(errno);
      ::unlink(tmp.c_str());
      return IoError(path, errno == EEXIST ? "exists (use --force to replace)" : "cannot create: " + why);
    }
    ::unlink(tmp.c_str());
  } else if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    ::unlink(tmp.c_str());
    return IoError(path, "cannot rename temporary file: " + why);
  }
  return SyncFolderOf(path);
}

}  // namespace sinsid::core
