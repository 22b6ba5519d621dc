// sinsid identify DRIVE... [--config FILE] [--params LIST] [--solver auto|ceres|nlopt:ALG]
//                 [--priors FILE] [--param-config FILE] [--holdout DRIVE]... -o DIR [--force] [--report]
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>

#include "commands.hpp"
#include "report_cli.hpp"
#include "sinsid/core/hash.hpp"
#include "sinsid/ident/parameters.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/solvers/identify_job.hpp"
#include "mpi_cli.hpp"

#ifndef SINSID_GIT_HASH
#define SINSID_GIT_HASH "unknown"
#endif

namespace sinsid::cli {
namespace {

// Set by SIGINT: the solvers stop at their next evaluation and the best point
// so far is written (a second Ctrl-C kills the process as usual).
std::atomic<bool> g_stop{false};
extern "C" void OnSigint(int) {
  g_stop.store(true);
  std::signal(SIGINT, SIG_DFL);
}


}  // namespace

void Register_identify(CLI::App& app, CommandRegistry& reg) {
  auto* sub = app.add_subcommand("identify", "Identify SINS error parameters from recorded drives (replay + Ceres/NLopt)");
  struct Args {
    std::vector<std::string> drives, truths, holdout;
    std::string config, params = "gm,biases,scale_factors,misalignments", solver = "auto", objective = "likelihood", priors,
                param_config, out, loss = "none", preset, differences = "forward";
    int max_rounds = 1, max_iterations = 10, max_evals = 120, threads = 2, starts = 1, restarts = 10;
    double max_time_s = 1e9, min_gain = 2.0, mpi_timeout_s = 600.0;
    bool force = false, list = false, quiet = false, report = false;
  };
  auto a = std::make_shared<Args>();
  sub->add_option("DRIVE", a->drives, "binary drives (.sdrv); parameters are shared across them");
  sub->add_option("--config", a->config, "starting replay config (factory calibration and filter model); "
                                         "a calibration.json of an earlier run also works");
  sub->add_option("--params", a->params, "comma-separated parameter names or groups (gm, stochastic, biases, "
                                         "scale_factors, misalignments); NAME:per_drive for one value per drive, NAME:shared for one "
                                         "value over all drives (turn-on biases are per drive by default with several drives)")
      ->capture_default_str();
  sub->add_option("--solver", a->solver, "auto (NLopt for stochastic, Ceres for deterministic), ceres, or nlopt:ALGORITHM")
      ->capture_default_str();
  sub->add_option("--objective", a->objective, "objective of the single-solver modes: likelihood, outage, residuals")
      ->capture_default_str();
  sub->add_option("--priors", a->priors, "noise-priors.json of `sinsid allan` (priors of matching parameters)");
  sub->add_option("--param-config", a->param_config, "JSON with bounds/priors/per_drive per parameter name");
  sub->add_option("--preset", a->preset, "IMU grade preset navigation | tactical | mems: replay noise model and "
                  "alignment, default priors and bounds of the parameters (config keys override it)");
  sub->add_option("--holdout", a->holdout, "cross-validation drive: scored before/after, never fitted (repeatable)");
  sub->add_option("--truth", a->truths, "truth of each DRIVE in order: simulator truth file or gnss-ins-sim folder (adds INS-minus-truth scores)");
  sub->add_option("--max-rounds", a->max_rounds, "auto: rounds of the deterministic and stochastic stages before the joint stage")
      ->capture_default_str();
  sub->add_option("--min-gain", a->min_gain,
                  "a parameter is updated when prior sigma / posterior sigma >= this (else held at factory)")
      ->capture_default_str();
  sub->add_option("--differences", a->differences,
                  "finite differences of the replay for the Ceres Jacobians and the posterior: forward (n replays, from "
                  "the evaluation at the point) or central (2n replays)")
      ->capture_default_str();
  sub->add_option("--max-iterations", a->max_iterations, "Ceres iterations per stage")->capture_default_str();
  sub->add_option("--max-evals", a->max_evals, "NLopt evaluations per start, restarts included")->capture_default_str();
  sub->add_option("--restarts", a->restarts,
                  "NLopt local algorithms: restarts from the best point while a run still improved the objective by > 0.05")
      ->capture_default_str();
  sub->add_option("--starts", a->starts, "NLopt multi-start count")->capture_default_str();
  sub->add_option("--max-time", a->max_time_s, "time budget per solver stage (s)");
  sub->add_option("--loss", a->loss, "Ceres robust loss: none, huber, cauchy")->capture_default_str();
  sub->add_option("--threads", a->threads, "parallel replays (results do not depend on it)")->capture_default_str();
  sub->add_option("--mpi-timeout", a->mpi_timeout_s,
                  "under mpirun: seconds rank 0 waits for a rank's answer; then the run stops, writes the best "
                  "point so far and fails naming the rank")
      ->capture_default_str();
  sub->add_option("-o,--output", a->out, "output folder (calibration.json, qa.json, trace.csv)");
  sub->add_flag("--force", a->force, "replace existing output files");
  sub->add_flag("--list-params", a->list, "list every parameter name with its unit and exit");
  sub->add_flag("-q,--quiet", a->quiet, "no progress on stderr");
  sub->add_flag("--report", a->report, "also write DIR/report.html (as `sinsid report DIR`)");
  sub->callback([&reg, a] {
    reg.action = [a]() -> int {
      // Under mpirun every rank parses the same command line; rank 0 runs
      // the solver and writes, the others answer its replay batches.
      MpiCli mpi;
      if (Status s = mpi.Start(a->mpi_timeout_s, &g_stop); !s) return Fail(s.error());
      if (a->list && mpi.worker()) return 0;
      if (a->list) {
        for (const auto& d : ident::AllParameterDefs()) {
          std::printf("%-44s %-12s %s\n", d.name.c_str(), d.unit.c_str(), d.description.c_str());
        }
        return 0;
      }
      if (a->report && !mpi.worker()) {
        if (Status s = CheckRunReportWritable(a->out, a->force); !s) return Fail(s.error());
      }
      solvers::IdentifyRequest q;
      q.drives = a->drives, q.holdout = a->holdout, q.truth = a->truths;
      q.config = a->config, q.preset = a->preset, q.params = a->params;
      q.priors = a->priors, q.param_config = a->param_config;
      q.solver = a->solver, q.objective = a->objective, q.loss = a->loss;
      q.max_rounds = a->max_rounds, q.max_iterations = a->max_iterations, q.max_evals = a->max_evals;
      q.threads = a->threads, q.starts = a->starts, q.restarts = a->restarts;
      q.max_time_s = a->max_time_s, q.min_gain = a->min_gain, q.differences = a->differences;
      q.output = a->out, q.force = a->force;
      if (mpi.worker()) return mpi.RunWorker(q);
      solvers::IdentifyJobHooks h;
      mpi.SetHooks(&h, q.threads);
      h.tool_version = SINSID_VERSION;
      h.git_hash = SINSID_GIT_HASH;
      h.started_utc = UtcNowSeconds();
      h.stop = &g_stop;
      h.note = [](const std::string& n) { std::cerr << n << "\n"; };
      const auto t0 = std::chrono::steady_clock::now();
      if (!a->quiet) {
        h.progress = [t0](const std::string& stage, const solvers::TraceEntry& t) {
          const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
          std::fprintf(stderr, "identify %-20s it %4d  objective %.6g  best %.6g  evals %5lld  %7.1f s\n", stage.c_str(),
                       t.iteration, t.objective, t.best, static_cast<long long>(t.evaluations), el);
        };
      }
      std::signal(SIGINT, OnSigint);
      auto job = solvers::RunIdentifyJob(q, h);
      std::signal(SIGINT, SIG_DFL);
      mpi.EndJob(a->quiet);
      if (!job) return mpi.Finish(Fail(job.error()));
      const solvers::IdentifyResult* r = &job->result;
      int updated = 0;
      for (const auto& p : r->parameters) updated += p.updated ? 1 : 0;
      std::fprintf(stderr, "identify: %d of %zu parameters updated, %lld replays, %.1f s%s -> %s\n", updated,
                   r->parameters.size(), static_cast<long long>(r->evaluations), r->wall_s,
                   r->interrupted ? " (interrupted: best so far written)" : "", a->out.c_str());
      if (!r->before.empty() && !r->after.empty()) {
        std::fprintf(stderr, "identify: outage dS rms %.2f m -> %.2f m, innovation objective %.6g -> %.6g (drive 1)\n",
                     r->before[0].outage_ds_rms_m, r->after[0].outage_ds_rms_m, r->before[0].innovation_objective,
                     r->after[0].innovation_objective);
      }
      if (a->report) {
        report::ReportOptions ropt = BaseReportOptions();
        ropt.overwrite = true;  // checked above: absent, or --force
        if (Status s = WriteRunReport(a->out, RunReportPath(a->out), ropt); !s) return Fail(s.error());
      }
      return mpi.Finish(r->interrupted ? 130 : 0);
    };
  });
}

}  // namespace sinsid::cli
