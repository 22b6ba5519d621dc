#pragma once
// Content hashes for provenance (SHA-256, OpenSSL) and fast block checksums
// for the binary drive format (XXH3-64, libxxhash).
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "sinsid/core/status.hpp"

namespace sinsid {

/// Lower-case hex SHA-256 of a byte range.
std::string Sha256Hex(const void* data, size_t size);
std::string Sha256Hex(std::string_view bytes);
/// SHA-256 of a whole file, streamed.
Expected<std::string> Sha256File(const std::string& path);

}  // namespace sinsid
