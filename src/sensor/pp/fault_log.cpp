// PP §5: fault log, episodes and the names of the fault types and actions.
#include "sensor/pp/fault_log.hpp"

namespace sinsid::sensor {

const char* ChannelName(int channel) {
  static constexpr const char* kNames[] = {"gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z", "imu"};
  return (channel >= 0 && channel <= kNumChannels) ? kNames[channel] : "?";
}

const char* FaultTypeName(FaultType t) {
  switch (t) {
    case FaultType::kSpike: return "spike";
    case FaultType::kStuck: return "stuck";
    case FaultType::kDropout: return "dropout";
    case FaultType::kSaturation: return "saturation";
    case FaultType::kStep: return "step";
    case FaultType::kGoodnessOfFit: return "goodness_of_fit";
    case FaultType::kTimeOrder: return "time_order";
  }
  return "?";
}

const char* FaultActionName(FaultAction a) {
  switch (a) {
    case FaultAction::kFlagged: return "flagged";
    case FaultAction::kReplacedByPrediction: return "replaced_by_prediction";
    case FaultAction::kHeldLastGood: return "held_last_good";
    case FaultAction::kPredictorReset: return "predictor_reset";
    case FaultAction::kSampleDropped: return "sample_dropped";
    case FaultAction::kBridged: return "bridged";
  }
  return "?";
}

int64_t FaultCounts::total_episodes() const {
  int64_t n = 0;
  for (int64_t e : episodes) n += e;
  return n;
}

namespace pp {

int64_t FaultLog::Log(const FaultEvent& e) {
  const auto t = static_cast<size_t>(e.type);
  ++counts.episodes[t];
  ++counts.episodes_by_channel[e.channel][t];
  if (static_cast<int64_t>(events.size()) < capacity) {
    events.push_back(e);  // capacity reserved at construction: no allocation
    return static_cast<int64_t>(events.size()) - 1;
  }
  ++counts.not_logged;
  return -1;
}

void OpenEpisode(EpisodeState& ep, FaultLog& log, int c, FaultType type, FaultAction action, TimeNs t_ns,
                 int64_t index, int64_t duration, double statistic, double threshold) {
  const auto cu = static_cast<size_t>(c);
  FaultEvent e;
  e.t_ns = t_ns;
  e.sample_index = index;
  e.duration_samples = duration;
  e.channel = static_cast<uint8_t>(c);
  e.type = type;
  e.action = action;
  e.statistic = statistic;
  e.threshold = threshold;
  ep.open_event[cu] = log.Log(e);
  ep.open_type[cu] = static_cast<int8_t>(type);
  log.counts.samples[static_cast<size_t>(type)] += duration;
}

FaultAction ActionOf(Counteraction a) {
  switch (a) {
    case Counteraction::kReplaceByPrediction: return FaultAction::kReplacedByPrediction;
    case Counteraction::kHoldLastGood: return FaultAction::kHeldLastGood;
    case Counteraction::kFlagOnly: return FaultAction::kFlagged;
  }
  return FaultAction::kFlagged;
}

}  // namespace pp
}  // namespace sinsid::sensor
