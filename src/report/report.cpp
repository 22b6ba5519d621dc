// sinsid report: one self-contained HTML file per run folder (docs/report.md).
#include "sinsid/report/report.hpp"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "report/encode.hpp"
#include "report/report_internal.hpp"
#include "sinsid/core/hash.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/io/summary.hpp"

namespace sinsid::report {
namespace fs = std::filesystem;
using nlohmann::json;

namespace internal {
Status ColumnStore::Add(const std::string& name, const std::vector<double>& v, double scale) {
  if (Has(name)) return {};  // columns are shared by name between figures
  auto j = EncodeColumn(v, scale);
  if (!j) return Error{j.error().code, "report", 0, name, j.error().message};
  cols_[name] = std::move(*j);
  return {};
}
Status ColumnStore::AddEncoded(const std::string& name, nlohmann::json encoded) {
  cols_[name] = std::move(encoded);
  return {};
}
size_t ColumnStore::Size(const std::string& name) const {
  return Has(name) ? cols_.at(name).value("n", size_t{0}) : 0;
}

FigureResult Omit(std::string why) { return FigureResult{std::nullopt, std::move(why)}; }
FigureResult Show(nlohmann::json f) { return FigureResult{std::move(f), {}}; }

nlohmann::json FigureSpec(const std::string& id, const std::string& type, const std::string& title,
                          const std::string& xlabel, const std::string& ylabel, const std::string& note) {
  json f = {{"id", id}, {"type", type}, {"title", title}, {"paper", ""}, {"xlabel", xlabel}, {"ylabel", ylabel},
            {"series", json::array()}, {"shade_outages", false}};
  if (!note.empty()) f["note"] = note;
  return f;
}
nlohmann::json SeriesSpec(const std::string& label, const std::string& x, const std::string& y, const std::string& color,
                          bool points, bool dashed) {
  json s = {{"label", label}, {"x", x}, {"y", y}, {"color", color}};
  if (points) s["points"] = true;
  if (dashed) s["dash"] = true;
  return s;
}
}  // namespace internal

namespace {

Expected<std::string> ReadText(const std::string& path, const std::string& hint) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return IoError(path, "missing or unreadable" + hint);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

Expected<json> ReadJson(const std::string& path) {
  auto t = ReadText(path, " (expected in a run output folder)");
  if (!t) return t.error();
  json j = json::parse(*t, nullptr, false);
  if (j.is_discarded()) return BadInput(path, 0, "", "not valid JSON");
  return j;
}

// Source-tree web/ folder: from the compile definition when the build sets
// one, else next to this source file (CMake compiles with absolute paths).
std::string SourceWebDir() {
#ifdef SINSID_SOURCE_DIR
  return (fs::path(SINSID_SOURCE_DIR) / "web").string();
#else
  return (fs::path(__FILE__).parent_path().parent_path().parent_path() / "web").string();
#endif
}

std::string Escape(const std::string& s) { return HtmlEscape(s); }

// Inline <script>/<style> content must not close its element early.
Status CheckInline(const std::string& text, const std::string& file, const char* tag) {
  std::string low = text;
  for (auto& c : low) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (low.find(std::string("</") + tag) != std::string::npos) {
    return BadInput(file, 0, "", std::string("contains \"</") + tag + "\": cannot be embedded inline");
  }
  return {};
}

std::string UplotVersion(const std::string& web_dir) {
  std::ifstream in(fs::path(web_dir) / "node_modules" / "uplot" / "package.json");
  json j = json::parse(in, nullptr, false);
  return j.is_object() ? j.value("version", std::string("unknown")) : "unknown";
}

}  // namespace

Expected<std::string> FindWebDir(const std::string& override_dir) {
  std::string dir = override_dir;
  std::string from = "--web-dir";
  if (dir.empty()) {
    if (const char* e = std::getenv("SINSID_WEB_DIR"); e && *e) dir = e, from = "SINSID_WEB_DIR";
  }
  if (dir.empty()) dir = SourceWebDir(), from = "source tree";
  for (const char* f : {"report.js", "report.css"}) {
    if (!fs::exists(fs::path(dir) / f)) return IoError((fs::path(dir) / f).string(), "report front end missing (web folder from " + from + ")");
  }
  for (const char* f : {"node_modules/uplot/dist/uPlot.iife.min.js", "node_modules/uplot/dist/uPlot.min.css"}) {
    if (!fs::exists(fs::path(dir) / f)) {
      return IoError((fs::path(dir) / f).string(), "uPlot not installed: run `npm ci` (or `npm install`) in " + dir);
    }
  }
  return dir;
}

namespace {

// Build every figure of a registry; series with no finite value are dropped,
// a figure left empty (or one that cannot be drawn) is listed as not shown.
template <class Run>
Status BuildFigures(const std::vector<internal::FigureDefT<Run>>& defs, const Run& run, internal::ColumnStore& cols,
                    json* figures, json* omitted, ReportInfo* info) {
  for (const auto& def : defs) {
    auto r = def.build(run, cols);
    if (!r) return r.error();
    if (!r->spec) {
      omitted->push_back({{"id", def.id}, {"title", def.title}, {"reason", r->omitted_reason}});
      info->omitted.push_back(def.id + ": " + r->omitted_reason);
      continue;
    }
    json f = *r->spec;
    json kept = json::array();
    std::vector<int> new_index;  // old series index -> kept index, -1 dropped
    for (const auto& s : f["series"]) {
      // Series of the table-like types carry their own row count ("n").
      const bool ok = s.contains("y") ? (cols.json().contains(s["y"].get<std::string>()) &&
                                         cols.json()[s["y"].get<std::string>()].value("f", 0) > 0)
                                      : s.value("n", 0) > 0;
      new_index.push_back(ok ? static_cast<int>(kept.size()) : -1);
      if (ok) kept.push_back(s);
    }
    if (f.contains("bands")) {  // bands refer to series by index: remap, drop those that lost a side
      json bands = json::array();
      for (const auto& b : f["bands"]) {
        const int hi = new_index.at(b["hi"].get<size_t>()), lo = new_index.at(b["lo"].get<size_t>());
        if (hi >= 0 && lo >= 0) bands.push_back({{"hi", hi}, {"lo", lo}});
      }
      f["bands"] = bands;
    }
    if (kept.empty()) {
      omitted->push_back({{"id", def.id}, {"title", def.title}, {"reason", "no finite values in the run's data"}});
      info->omitted.push_back(def.id + ": no finite values");
      continue;
    }
    f["series"] = std::move(kept);
    f["group"] = def.group;
    figures->push_back(std::move(f));
  }
  info->figures = static_cast<int>(figures->size());
  return {};
}

json HashRows(const fs::path& dir, const std::vector<std::string>& files) {
  json hashes = json::array();
  for (const auto& f : files) {
    auto h = Sha256File((dir / f).string());
    if (h) hashes.push_back({f, *h});
  }
  return hashes;
}

// The one HTML file: data, uPlot and the front end inline, a strict CSP.
Status WriteHtml(json data, const std::string& web_dir, const std::string& out_html, ReportInfo* local) {
  std::string data_text = data.dump();
  // "</" inside a JSON string could close the <script> element: escape it.
  for (size_t p = 0; (p = data_text.find("</", p)) != std::string::npos; p += 3) data_text.replace(p, 2, "<\\/");

  const fs::path wd(web_dir);
  auto ujs = ReadText((wd / "node_modules/uplot/dist/uPlot.iife.min.js").string(), "");
  auto ucss = ReadText((wd / "node_modules/uplot/dist/uPlot.min.css").string(), "");
  auto rjs = ReadText((wd / "report.js").string(), "");
  auto rcss = ReadText((wd / "report.css").string(), "");
  for (auto* t : {&ujs, &ucss, &rjs, &rcss}) {
    if (!*t) return t->error();
  }
  if (Status s = CheckInline(*ujs, (wd / "node_modules/uplot/dist/uPlot.iife.min.js").string(), "script"); !s) return s;
  if (Status s = CheckInline(*rjs, (wd / "report.js").string(), "script"); !s) return s;
  if (Status s = CheckInline(*ucss + *rcss, (wd / "report.css").string(), "style"); !s) return s;

  const std::string title = data["title"].get<std::string>();
  std::string html;
  html.reserve(data_text.size() + ujs->size() + 65536);
  html += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
  // No request may leave the file: everything is inline, nothing else is
  // allowed; the column decoder's worker is built from a blob: of the inline script.
  html += "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; script-src 'unsafe-inline'; "
          "worker-src blob:; style-src 'unsafe-inline'; img-src data:\">\n";
  html += "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n";
  html += "<title>" + Escape(title) + "</title>\n";
  html += "<style>\n" + *ucss + "\n" + *rcss + "\n</style>\n</head>\n<body>\n";
  html += "<div id=\"report\"><h1>" + Escape(title) + "</h1><p id=\"loading\">Loading data...</p></div>\n";
  html += "<pre id=\"sinsid-status\" hidden>{\"done\":false}</pre>\n";
  html += "<script id=\"sinsid-data\" type=\"application/json\">" + data_text + "</script>\n";
  html += "<script>\n" + *ujs + "\n</script>\n";
  html += "<script>\n" + *rjs + "\n</script>\n</body>\n</html>\n";

  const fs::path tmp = fs::path(out_html + ".tmp");
  {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) return IoError(out_html, "cannot write");
    out << html;
    if (!out) return IoError(out_html, "write failed");
  }
  std::error_code ec;
  fs::rename(tmp, out_html, ec);
  if (ec) return IoError(out_html, "cannot move the finished report into place: " + ec.message());
  local->html_bytes = static_cast<int64_t>(html.size());
  return {};
}

json Footer(const ReportInfo& local, const ReportOptions& opt, const fs::path& dir) {
  return {{"uplot_version", local.uplot_version}, {"uplot_license", "MIT (c) Leon Sorokin"},
          {"tool", "sinsid " + opt.tool_version}, {"run_dir", fs::absolute(dir).lexically_normal().string()}};
}

Status WriteReplayReport(const fs::path& dir, json summary, const std::string& out_html,
                         const ReportOptions& opt, ReportInfo* local) {
  const std::string run_dir = dir.string();
  // Name every missing file at once.
  std::string missing;
  for (const char* f : {"nav.csv", "sensor_estimates.csv", "innovations.csv", "faults.csv", "config.resolved.json"}) {
    if (!fs::exists(dir / f)) missing += std::string(missing.empty() ? "" : ", ") + f;
  }
  if (!missing.empty()) return IoError(run_dir, "incomplete replay output folder: missing " + missing);

  internal::ReplayRun run;
  run.dir = run_dir;
  run.summary = std::move(summary);
  auto cfgj = ReadJson((dir / "config.resolved.json").string());
  if (!cfgj) return cfgj.error();
  run.config = *cfgj;
  auto cfg = replay::ReplayConfigFromJson(run.config, (dir / "config.resolved.json").string());
  if (!cfg) return cfg.error();
  run.cfg = *cfg;
  using internal::ReadCsv;
  auto nav = ReadCsv((dir / "nav.csv").string(), {"time_s", "lat_deg", "lon_deg", "h_m", "ve_mps", "vn_mps", "vu_mps",
                                                  "heading_deg", "pitch_deg", "roll_deg"});
  if (!nav) return nav.error();
  if (nav->rows() == 0) return BadInput((dir / "nav.csv").string(), 2, "", "no navigation rows: nothing to report");
  run.nav = std::move(*nav);
  auto est = ReadCsv((dir / "sensor_estimates.csv").string(), {"time_s"});
  if (!est) return est.error();
  run.est = std::move(*est);
  auto inn = ReadCsv((dir / "innovations.csv").string(), {"time_s", "kind", "outcome", "z_e", "z_n", "z_u", "d2"},
                     {"kind", "outcome"});
  if (!inn) return inn.error();
  run.innov = std::move(*inn);
  auto flt = ReadCsv((dir / "faults.csv").string(), {"time_s", "channel", "type"});
  if (!flt) return flt.error();
  run.faults = std::move(*flt);
  for (const auto& o : run.summary.value("outages", json::array())) {
    const double a = o.value("start_s", 0.0);
    run.outages_s.emplace_back(a, a + o.value("length_s", 0.0));
  }
  run.lat0_rad = run.nav.num[1][0] * kDegToRad;
  run.lon0_rad = run.nav.num[2][0] * kDegToRad;
  run.h0_m = run.nav.num[3][0];
  run.raw_signals = opt.raw_signals;
  run.truth = opt.truth;

  // The drive: checked against the run by content hash.
  std::optional<io::Drive> loaded;
  std::string drive_label = "drive";
  if (opt.drive) {
    run.drive = opt.drive;
  } else if (!opt.drive_path.empty()) {
    auto d = io::ReadDriveFile(opt.drive_path);
    if (!d) return d.error();
    loaded = std::move(*d);
    run.drive = &*loaded;
    drive_label = opt.drive_path;
  }
  if (run.drive) {
    const std::string want = run.summary.value("drive", json::object()).value("content_sha256", std::string());
    const std::string have = io::DriveContentSha256(*run.drive);
    if (want != have) {
      return BadInput(drive_label, 0, "content_sha256",
                      "this drive (" + have.substr(0, 12) + "...) is not the one of the run (summary.json: " +
                          want.substr(0, 12) + "...)");
    }
  }

  // The front end is looked up after the run's files are checked.
  auto web = FindWebDir(opt.web_dir);
  if (!web) return web.error();
  local->uplot_version = UplotVersion(*web);
  internal::ColumnStore cols;
  json figures = json::array(), omitted = json::array();
  if (Status s = BuildFigures(internal::ReplayFigures(), run, cols, &figures, &omitted, local); !s) return s;
  json data;
  data["schema"] = "sinsid-report-data/1";
  data["kind"] = "replay";
  data["title"] = "sinsid replay report: " + run.summary["drive"].value("name", std::string("?"));
  data["table"] = internal::ReplaySummaryTable(run, opt.tool_version);
  data["hashes"] = HashRows(dir, {"summary.json", "config.resolved.json", "nav.csv"});
  json ow = json::array();
  for (const auto& [a, b] : run.outages_s) ow.push_back({a, b});
  data["outages"] = ow;
  data["figures"] = std::move(figures);
  data["omitted"] = std::move(omitted);
  data["columns"] = cols.json();
  data["footer"] = Footer(*local, opt, dir);
  return WriteHtml(std::move(data), *web, out_html, local);
}

// Identify and Allan folders: the run's figures, then the data block and the
// page (the front end is looked up after the run's files are checked).
template <class Run>
Status WriteFolderReport(const fs::path& dir, const Run& run, const std::vector<internal::FigureDefT<Run>>& defs,
                         const char* kind, const std::string& title, json table, const std::vector<std::string>& files,
                         const std::string& out_html, const ReportOptions& opt, ReportInfo* local) {
  auto web = FindWebDir(opt.web_dir);
  if (!web) return web.error();
  local->uplot_version = UplotVersion(*web);
  internal::ColumnStore cols;
  json figures = json::array(), omitted = json::array();
  if (Status s = BuildFigures(defs, run, cols, &figures, &omitted, local); !s) return s;
  json data;
  data["schema"] = "sinsid-report-data/1";
  data["kind"] = kind;
  data["title"] = title;
  data["table"] = std::move(table);
  data["hashes"] = HashRows(dir, files);
  data["outages"] = json::array();
  data["figures"] = std::move(figures);
  data["omitted"] = std::move(omitted);
  data["columns"] = cols.json();
  data["footer"] = Footer(*local, opt, dir);
  return WriteHtml(std::move(data), *web, out_html, local);
}

Status WriteIdentifyReport(const fs::path& dir, const std::string& out_html,
                           const ReportOptions& opt, ReportInfo* local) {
  auto run = internal::ReadIdentifyRun(dir.string());
  if (!run) return run.error();
  run->to_value = opt.solver_to_value;
  std::string drives;
  for (const auto& m : run->qa["metrics"]["before"]) {
    drives += (drives.empty() ? "" : ", ") + fs::path(m.value("drive", std::string("?"))).filename().string();
  }
  return WriteFolderReport(dir, *run, internal::IdentifyFigures(*run), "identify",
                           "sinsid identification report: " + (drives.empty() ? dir.filename().string() : drives),
                           internal::IdentifySummaryTable(*run, opt.tool_version),
                           {"qa.json", "calibration.json", "trace.csv"}, out_html, opt, local);
}

Status WriteAllanReport(const fs::path& dir, const std::string& out_html,
                        const ReportOptions& opt, ReportInfo* local) {
  auto run = internal::ReadAllanRun(dir.string());
  if (!run) return run.error();
  std::string inputs;
  for (const auto& i : run->allan.value("inputs", json::array())) {
    if (i.is_string()) inputs += (inputs.empty() ? "" : ", ") + fs::path(i.get<std::string>()).filename().string();
  }
  std::vector<std::string> files = {"allan.json"};
  for (const auto& c : run->channels) files.push_back("allan_" + c.name + ".csv");
  return WriteFolderReport(dir, *run, internal::AllanFigures(*run), "allan",
                           "sinsid Allan report: " + (inputs.empty() ? dir.filename().string() : inputs),
                           internal::AllanSummaryTable(*run, opt.tool_version), files, out_html, opt, local);
}

}  // namespace

Status WriteReport(const std::string& run_dir, const std::string& out_html, const ReportOptions& opt, ReportInfo* info) {
  if (!fs::is_directory(run_dir)) return IoError(run_dir, "not a folder (expected a sinsid run output folder)");
  if (fs::exists(out_html) && !opt.overwrite) {
    return Error{ErrorCode::kBadUsage, out_html, 0, {}, "exists; refusing to overwrite (use --force)"};
  }
  const fs::path dir(run_dir);
  // The kind of run from the files it wrote: replay summary.json, identify
  // qa.json/calibration.json/trace.csv, allan allan.json.
  enum class Kind { kReplay, kIdentify, kAllan } kind;
  if (fs::exists(dir / "summary.json")) {
    kind = Kind::kReplay;
  } else if (fs::exists(dir / "qa.json") || fs::exists(dir / "calibration.json") || fs::exists(dir / "trace.csv")) {
    kind = Kind::kIdentify;
  } else if (fs::exists(dir / "allan.json")) {
    kind = Kind::kAllan;
  } else {
    return IoError(run_dir, "not a sinsid run output folder: no summary.json (replay), qa.json + calibration.json + "
                            "trace.csv (identify) or allan.json (allan)");
  }
  std::optional<json> summary;
  if (kind == Kind::kReplay) {
    auto s = ReadJson((dir / "summary.json").string());
    if (!s) return s.error();
    const std::string schema = s->is_object() ? s->value("schema", std::string()) : std::string();
    if (schema != "sinsid-replay-summary/1") {
      return BadInput((dir / "summary.json").string(), 0, "schema",
                      "'" + schema + "': not a replay summary this report knows (sinsid-replay-summary/1)");
    }
    summary = std::move(*s);
  }
  ReportInfo local;
  Status st;
  switch (kind) {
    case Kind::kReplay: st = WriteReplayReport(dir, std::move(*summary), out_html, opt, &local); break;
    case Kind::kIdentify: st = WriteIdentifyReport(dir, out_html, opt, &local); break;
    case Kind::kAllan: st = WriteAllanReport(dir, out_html, opt, &local); break;
  }
  if (!st) return st;
  if (info) *info = std::move(local);
  return {};
}

std::string HtmlEscape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

}  // namespace sinsid::report
