#pragma once
// Parameters and state of all primary-processing stages, owned by
// PrimaryProcessor (internal::PrimaryStatePtr). Each stage's structs and
// equations are in the file named after it (PP §n in the comments):
//   compensation     PP §2    calibration and mounting, thermal re-evaluation
//   predictor        PP §3.1-3.2  local predictor, robust noise scale
//   spike            PP §3.3  predictive chi-square test
//   goodness_of_fit  PP §3.4  windowed chi^2 / omega^2 test
//   smoothing        PP §4    recurrent smoother
//   fault_log        PP §5    fault log, episodes, counteractions
//   dropout          PP §5, §5.4  invalid / non-finite samples, time gaps
//   saturation       PP §5, §5.3
//   step             PP §5.1-5.2, §5.5  CUSUM, large steps
//   stuck, quantum   PP §5.6  quantized data and the stuck test
//   decimation       PP §6    raw increments, coning / sculling, NavIncrement
#include "sensor/pp/compensation.hpp"
#include "sensor/pp/decimation.hpp"
#include "sensor/pp/dropout.hpp"
#include "sensor/pp/fault_log.hpp"
#include "sensor/pp/goodness_of_fit.hpp"
#include "sensor/pp/predictor.hpp"
#include "sensor/pp/quantum.hpp"
#include "sensor/pp/saturation.hpp"
#include "sensor/pp/smoothing.hpp"
#include "sensor/pp/spike.hpp"
#include "sensor/pp/step.hpp"
#include "sensor/pp/stuck.hpp"

namespace sinsid::sensor {
namespace pp {

/// Constants derived from the config and the stream at construction; for
/// the fast path (PP §9), disabled detectors have thresholds that never fire.
struct Params {
  PredictorParams predictor;
  SpikeParams spike;
  StuckParams stuck;
  QuantumParams quantum;
  StepParams step;
  GofParams gof;
  SaturationParams saturation;
  DropoutParams dropout;
  SmoothingParams smoothing;
};

/// State of the robust filter and the smoother of the six channels as a
/// struct of arrays (PP §9), by stage: the fast path of Push() updates all
/// channels together (Eigen::Array<double, 6, 1> maps on the 16-byte aligned
/// arrays). Fields a fault sets (episode, spike.outlier_run) and the
/// stuck-run start/snapshot after an all-channel restart are brought up to
/// date lazily (PP §9). Reset() value-initializes it.
struct FilterBank {
  PredictorState predictor;
  SpikeState spike;
  StuckState stuck;
  QuantumState quantum;
  StepState step;
  GofState gof;
  EpisodeState episode;
  SmootherState smoother;
};

}  // namespace pp

namespace internal {
struct PrimaryState {
  pp::Params p;
  pp::FilterBank f;
  // The second stage of Push() (PrimaryProcessor::Integrate) owns comp and
  // dec and may run on another thread than the first. (alignas(64) here, to
  // keep them off the first stage's cache lines, made Push() 40 % slower on
  // the 2-core test machine: left as is; the lines they share with f and log
  // are not written per sample.)
  pp::Compensation comp;
  pp::DecimationState dec;
  pp::FaultLog log;
};
}  // namespace internal
}  // namespace sinsid::sensor
