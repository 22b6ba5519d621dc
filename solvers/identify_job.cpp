// One identification job, see include/sinsid/solvers/identify_job.hpp.
#include "sinsid/solvers/identify_job.hpp"

#include <cmath>
#include <algorithm>
#include <filesystem>
#include <fstream>

#include "sinsid/core/hash.hpp"
#include "sinsid/ident/parameters.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/replay/preset.hpp"
#include "sinsid/replay/reference_loader.hpp"

namespace sinsid::solvers {
namespace {

Expected<nlohmann::json> ReadJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) return IoError(path, "cannot open");
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded()) return BadInput(path, 0, "", "not valid JSON");
  return j;
}

}  // namespace

Expected<IdentifyRequest> IdentifyRequestFromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) return BadInput(where, 0, "", "identify request must be a JSON object");
  IdentifyRequest r;
  auto bad = [&](const std::string& k, const std::string& m) { return BadInput(where, 0, k, m); };
  for (const auto& [k, v] : j.items()) {
    auto str = [&](std::string* out) -> Status {
      if (!v.is_string()) return bad(k, "expected a string");
      *out = v.get<std::string>();
      return {};
    };
    auto strs = [&](std::vector<std::string>* out) -> Status {
      if (!v.is_array() || !std::all_of(v.begin(), v.end(), [](const auto& e) { return e.is_string(); })) {
        return bad(k, "expected an array of strings");
      }
      *out = v.get<std::vector<std::string>>();
      return {};
    };
    auto num_i = [&](int* out) -> Status {
      if (!v.is_number_integer()) return bad(k, "expected an integer");
      *out = v.get<int>();
      return {};
    };
    auto num = [&](double* out) -> Status {
      if (!v.is_number()) return bad(k, "expected a number");
      *out = v.get<double>();
      return {};
    };
    Status s;
    if (k == "drives") s = strs(&r.drives);
    else if (k == "holdout") s = strs(&r.holdout);
    else if (k == "truth") s = strs(&r.truth);
    else if (k == "config") s = str(&r.config);
    else if (k == "preset") s = str(&r.preset);
    else if (k == "params") s = str(&r.params);
    else if (k == "priors") s = str(&r.priors);
    else if (k == "param-config") s = str(&r.param_config);
    else if (k == "solver") s = str(&r.solver);
    else if (k == "objective") s = str(&r.objective);
    else if (k == "loss") s = str(&r.loss);
    else if (k == "max-rounds") s = num_i(&r.max_rounds);
    else if (k == "max-iterations") s = num_i(&r.max_iterations);
    else if (k == "max-evals") s = num_i(&r.max_evals);
    else if (k == "threads") s = num_i(&r.threads);
    else if (k == "starts") s = num_i(&r.starts);
    else if (k == "restarts") s = num_i(&r.restarts);
    else if (k == "max-time") s = num(&r.max_time_s);
    else if (k == "min-gain") s = num(&r.min_gain);
    else if (k == "differences") s = str(&r.differences);
    else if (k == "output") s = str(&r.output);
    else if (k == "force") {
      if (!v.is_boolean()) return bad(k, "expected true or false");
      r.force = v.get<bool>();
    } else {
      return bad(k, "unknown key (the names of sinsid identify's flags without --)");
    }
    if (!s) return s.error();
  }
  return r;
}

nlohmann::json ToJson(const IdentifyRequest& r) {
  return {{"drives", r.drives},          {"holdout", r.holdout},
          {"truth", r.truth},            {"config", r.config},
          {"preset", r.preset},          {"params", r.params},
          {"priors", r.priors},          {"param-config", r.param_config},
          {"solver", r.solver},          {"objective", r.objective},
          {"loss", r.loss},              {"max-rounds", r.max_rounds},
          {"max-iterations", r.max_iterations}, {"max-evals", r.max_evals},
          {"threads", r.threads},        {"starts", r.starts},
          {"restarts", r.restarts},      {"max-time", r.max_time_s},
          {"min-gain", r.min_gain},      {"differences", r.differences},
          {"output", r.output},
          {"force", r.force}};
}

Status ValidateIdentifyRequest(const IdentifyRequest& r) {
  auto bad = [](const char* flag, const std::string& m) {
    return Error{ErrorCode::kBadUsage, "identify", 0, flag, m};
  };
  if (r.max_rounds < 0) return bad("max-rounds", "expected >= 0");
  if (r.max_iterations < 0) return bad("max-iterations", "expected >= 0");
  if (r.max_evals < 1) return bad("max-evals", "expected >= 1");
  if (r.threads < 1 || r.threads > 1024) return bad("threads", "expected 1 to 1024");
  if (r.starts < 1) return bad("starts", "expected >= 1");
  if (r.restarts < 0) return bad("restarts", "expected >= 0");
  if (!(r.max_time_s > 0)) return bad("max-time", "expected > 0 s");
  if (!(r.min_gain > 0) || !std::isfinite(r.min_gain)) return bad("min-gain", "expected a finite number > 0");
  if (r.loss != "none" && r.loss != "huber" && r.loss != "cauchy") return bad("loss", "expected none, huber or cauchy");
  if (!ident::DifferencesFromString(r.differences)) return bad("differences", "expected forward or central");
  if (!ident::ObjectiveKindFromString(r.objective)) return bad("objective", "expected likelihood, outage or residuals");
  if (r.solver != "auto" && r.solver != "ceres") {
    const auto algs = NloptAlgorithms();
    if (r.solver.rfind("nlopt:", 0) != 0 || std::find(algs.begin(), algs.end(), r.solver.substr(6)) == algs.end()) {
      return bad("solver", "expected auto, ceres or nlopt:ALGORITHM (" + std::to_string(algs.size()) + " algorithms)");
    }
  }
  if (!r.preset.empty() && !replay::FindImuPreset(r.preset)) return bad("preset", "expected navigation, tactical or mems");
  if (auto names = ident::ExpandParameterList(r.params); !names) {
    Error e = names.error();
    if (!e.field.empty() && e.field != "params") e.message = e.field + ": " + e.message;  // the name stays in the message
    e.field = "params";
    return e;
  }
  return {};
}

Expected<IdentifyJob> RunIdentifyJob(const IdentifyRequest& a, const IdentifyJobHooks& hooks) {
  if (Status s = ValidateIdentifyRequest(a); !s) return s.error();
  if (a.drives.empty()) return Error{ErrorCode::kBadUsage, "identify", 0, "DRIVE", "at least one drive is required"};
  if (a.output.empty()) return Error{ErrorCode::kBadUsage, "identify", 0, "--output", "output folder is required"};
  if (!a.truth.empty() && a.truth.size() != a.drives.size()) {
    return Error{ErrorCode::kBadUsage, "identify", 0, "--truth", "give one truth file per DRIVE, in order"};
  }
  if (!a.force) {  // before hours of replays, not after
    for (const char* f : {"calibration.json", "qa.json", "trace.csv"}) {
      const auto p = std::filesystem::path(a.output) / f;
      std::error_code ec;
      if (std::filesystem::exists(p, ec)) {
        return Error{ErrorCode::kBadUsage, p.string(), 0, {}, "exists; refusing to overwrite (use --force)"};
      }
    }
  }
  IdentifyJob job;
  OutputContext& ctx = job.context;
  ctx.tool_version = hooks.tool_version;
  ctx.git_hash = hooks.git_hash;
  ctx.started_utc = hooks.started_utc;
  // Drives (zero-copy) first: their import mappings may name the preset.
  // They outlive the problem (Identify returns before this function does).
  std::vector<io::Drive> loaded;
  std::vector<std::pair<std::string, std::string>> drive_inputs;
  loaded.reserve(a.drives.size() + a.holdout.size());
  for (size_t i = 0; i < a.drives.size() + a.holdout.size(); ++i) {
    const bool held = i >= a.drives.size();
    const std::string& path = held ? a.holdout[i - a.drives.size()] : a.drives[i];
    auto d = io::ReadDriveFile(path);
    if (!d) return d.error();
    loaded.push_back(std::move(*d));
    auto sha = Sha256File(path);
    if (!sha) return sha.error();
    drive_inputs.emplace_back(path, *sha);
  }
  nlohmann::json cj = nlohmann::json::object();
  if (!a.config.empty()) {
    auto j = ReadJson(a.config);
    if (!j) return j.error();
    cj = *j;
  }
  {
    std::vector<const io::DriveMetadata*> metas;
    for (const auto& d : loaded) metas.push_back(&d.meta);
    std::string note;
    if (Status s = replay::ResolveConfigPreset(a.preset, a.config, metas, &cj, &note); !s) return s.error();
    if (!note.empty() && hooks.note) hooks.note(note);
  }
  replay::ReplayConfig cfg;
  if (!cj.empty()) {
    // A calibration.json written by an earlier identification wraps the config.
    auto c = replay::ReplayConfigFromJson(cj, a.config.empty() ? "--preset" : a.config);
    if (!c) return c.error();
    cfg = *c;
  }
  ctx.config_sha256 = Sha256Hex(replay::ToJson(cfg).dump());
  auto names = ident::ExpandParameterList(a.params);
  if (!names) return names.error();
  auto params = ident::BindParameters(*names, cfg);
  if (!params) return params.error();
  for (const std::string* f : {&a.priors, &a.param_config}) {
    if (f->empty()) continue;
    auto j = ReadJson(*f);
    if (!j) return j.error();
    if (Status s = ident::ApplyParameterOverrides(*j, *f, &*params); !s) return s.error();
    auto sha = Sha256File(*f);
    if (sha) ctx.inputs.emplace_back(*f, *sha);
  }
  ctx.inputs.insert(ctx.inputs.end(), drive_inputs.begin(), drive_inputs.end());
  std::vector<replay::ReferenceTrajectory> refs(a.truth.size());
  for (size_t i = 0; i < a.truth.size(); ++i) {
    auto r = replay::LoadReference(a.truth[i]);
    if (!r) return r.error();
    refs[i] = std::move(*r);
  }
  std::vector<ident::DriveCase> cases, holdout;
  for (size_t i = 0; i < loaded.size(); ++i) {
    const bool held = i >= a.drives.size();
    ident::DriveCase c;
    c.name = held ? a.holdout[i - a.drives.size()] : a.drives[i];
    c.drive = &loaded[i];
    c.config = cfg;
    c.reference = (!held && i < refs.size()) ? &refs[i] : nullptr;
    (held ? holdout : cases).push_back(std::move(c));
  }
  JobInputs inputs;
  for (size_t i = 0; i < loaded.size(); ++i) {
    inputs.drives.push_back(&loaded[i]);
    inputs.references.push_back(i < refs.size() ? &refs[i] : nullptr);
  }
  if (hooks.serve) {
    if (Status s = hooks.serve(inputs); !s) return s.error();
    return job;
  }
  IdentifyOptions& o = job.options;
  o.solver = a.solver;
  auto kind = ident::ObjectiveKindFromString(a.objective);
  if (!kind) return kind.error();
  o.objective = *kind;
  o.max_rounds = a.max_rounds;
  o.min_information_gain = a.min_gain;
  auto diff = ident::DifferencesFromString(a.differences);
  if (!diff) return diff.error();
  o.differences = *diff;
  o.objective_options.threads = std::max(1, a.threads);
  o.ceres.max_iterations = a.max_iterations;
  o.ceres.max_time_s = a.max_time_s;
  o.ceres.loss = a.loss;
  o.nlopt.max_evaluations = a.max_evals;
  o.nlopt.max_time_s = a.max_time_s;
  o.nlopt.starts = a.starts;
  o.nlopt.max_restarts = a.restarts;
  o.stop = hooks.stop;
  o.progress = hooks.progress;
  if (hooks.make_evaluator) o.objective_options.evaluator = hooks.make_evaluator(inputs);
  auto r = Identify(cases, holdout, *params, o);
  if (!r) return r.error();
  job.result = std::move(*r);
  if (Status s = WriteIdentifyOutputs(job.result, o, ctx, a.output, a.force); !s) return s.error();
  // The result must not point into this function's drives.
  o.stop = nullptr;
  o.progress = nullptr;
  o.objective_options.evaluator = nullptr;
  return job;
}

}  // namespace sinsid::solvers
