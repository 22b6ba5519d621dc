#pragma once
// Each subcommand lives in its own cmd_<name>.cpp and registers a callback.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <string>

#include "sinsid/core/status.hpp"
#include "sinsid/io/drive.hpp"
#include "sinsid/replay/preset.hpp"

namespace sinsid::cli {

/// Holds the action of the chosen subcommand; Run() returns the exit status
/// (0 ok, 2 bad usage/input, 1 other failure).
struct CommandRegistry {
  std::function<int()> action;
  int Run() const { return action ? action() : 2; }
};

/// Print an error to stderr and return its exit status.
inline int Fail(const Error& e) {
  std::cerr << "sinsid: error: " << e.ToString() << "\n";
  return e.ExitStatus();
}

/// Write a small text output file; an existing file only with `force`.
inline Status WriteText(const std::filesystem::path& p, const std::string& text, bool force) {
  if (std::filesystem::exists(p) && !force) return IoError(p.string(), "exists (use --force to overwrite)");
  std::ofstream f(p);
  if (!f || !(f << text)) return IoError(p.string(), "cannot write");
  return {};
}

/// --preset NAME into a replay config object: sets "preset"; a config that
/// names a different preset is an error (which one would be meant?).
inline Status MergePresetOption(const std::string& preset, const std::string& config_path, nlohmann::json* j) {
  if (preset.empty()) return {};
  if (!j->is_object()) return BadInput(config_path, 0, "", "config must be a JSON object");
  if (j->contains("preset") && (*j)["preset"] != preset) {
    return Error{ErrorCode::kBadUsage, config_path, 0, "preset",
                 "config says preset " + (*j)["preset"].dump() + ", --preset says \"" + preset + "\""};
  }
  (*j)["preset"] = preset;
  return {};
}

/// After MergePresetOption: a config that names no preset takes the one the
/// drives' import mappings name (replay::PresetNamedByDrives), said on stderr;
/// one that names another keeps its own, also said.
inline Status MergeDrivePreset(const std::vector<const io::DriveMetadata*>& drives, nlohmann::json* j) {
  auto named = replay::PresetNamedByDrives(drives);
  if (!named) return named.error();
  if (named->empty()) return {};
  if (!j->contains("preset")) {
    (*j)["preset"] = *named;
    std::cerr << "preset " << *named << " (named by the drive's import mapping)\n";
  } else if ((*j)["preset"] != *named) {
    std::cerr << "preset " << (*j)["preset"].get<std::string>() << " (the config or --preset; the drive's import mapping names "
              << *named << ")\n";
  }
  return {};
}

void RegisterAll(CLI::App& app, CommandRegistry& reg);

}  // namespace sinsid::cli
