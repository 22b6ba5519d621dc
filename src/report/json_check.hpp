#pragma once
// Type checks of the JSON files of run folders: a malformed file is named with
// the JSON path of the bad field ("qa.json: field 'parameters[2].sigma':
// expected a number or null"), never read as a silent default.
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "sinsid/core/status.hpp"

namespace sinsid::report::internal {

enum class JType { kObject, kArray, kString, kNumber, kNumberOrNull, kInteger, kBool };

inline const char* JTypeName(JType t) {
  switch (t) {
    case JType::kObject: return "an object";
    case JType::kArray: return "an array";
    case JType::kString: return "a string";
    case JType::kNumber: return "a number";
    case JType::kNumberOrNull: return "a number or null";
    case JType::kInteger: return "an integer";
    case JType::kBool: return "true or false";
  }
  return "?";
}

inline bool IsType(const nlohmann::json& v, JType t) {
  switch (t) {
    case JType::kObject: return v.is_object();
    case JType::kArray: return v.is_array();
    case JType::kString: return v.is_string();
    case JType::kNumber: return v.is_number();
    case JType::kNumberOrNull: return v.is_number() || v.is_null();
    case JType::kInteger: return v.is_number_integer() || v.is_number_unsigned();
    case JType::kBool: return v.is_boolean();
  }
  return false;
}

/// Checker bound to one file; `at` is the JSON path of `parent` ("" for the root).
struct JsonFile {
  std::string path;
  nlohmann::json root;

  /// parent[key] must exist and have type t.
  [[nodiscard]] Status Need(const nlohmann::json& parent, const std::string& at, const std::string& key, JType t) const {
    const std::string field = at.empty() ? key : at + "." + key;
    if (!parent.is_object() || !parent.contains(key)) return BadInput(path, 0, field, "missing");
    if (!IsType(parent[key], t)) return BadInput(path, 0, field, std::string("expected ") + JTypeName(t));
    return {};
  }
  /// Optional key: absent is fine, present must have type t.
  [[nodiscard]] Status May(const nlohmann::json& parent, const std::string& at, const std::string& key, JType t) const {
    if (!parent.is_object() || !parent.contains(key)) return {};
    return Need(parent, at, key, t);
  }
};

/// Parse a JSON file (missing: IoError naming it; invalid: BadInput with the
/// byte offset of the parse error).
inline Expected<JsonFile> ReadJsonFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return IoError(path, "missing or unreadable (expected in the run output folder)");
  std::ostringstream ss;
  ss << in.rdbuf();
  JsonFile f;
  f.path = path;
  try {
    f.root = nlohmann::json::parse(ss.str());
  } catch (const nlohmann::json::parse_error& e) {
    return BadInput(path, 0, "", std::string("not valid JSON (") + e.what() + ")");
  }
  if (!f.root.is_object()) return BadInput(path, 0, "", "expected a JSON object at the top level");
  return f;
}

}  // namespace sinsid::report::internal
