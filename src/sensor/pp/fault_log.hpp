#pragma once
// PP §5: the fault log, the open fault episode of each channel, and the
// configured counteraction of each fault type.
#include <vector>

#include "sensor/pp/common.hpp"

namespace sinsid::sensor::pp {

/// The log reserved to its cap at construction: Log() never allocates;
/// events beyond the cap are counted, not stored.
struct FaultLog {
  std::vector<FaultEvent> events;
  FaultCounts counts;
  int64_t capacity = 0;

  /// Counts the event and stores it when below the cap: its index, else -1.
  int64_t Log(const FaultEvent& e);
  /// Back to empty (no reallocation).
  void Clear() {
    events.clear();
    counts = {};
  }
};

/// The episode each channel is in: a fault that lasts several samples (a
/// stuck or dropout run, a spike run) is one event whose duration grows.
struct EpisodeState {
  alignas(16) A6<int64_t> open_event{};  // index into the log of the open episode, -1 none / not stored
  A6<int8_t> open_type{};                // FaultType of the open episode, -1 none
};

/// Logs a new episode on channel c and makes it the open one.
void OpenEpisode(EpisodeState& ep, FaultLog& log, int c, FaultType type, FaultAction action, TimeNs t_ns,
                 int64_t index, int64_t duration, double statistic, double threshold);

/// The open episode of channel c (of this fault type) lasts one more sample.
SINSID_PP_INLINE void ExtendEpisode(const EpisodeState& ep, FaultLog& log, size_t c, int8_t fault) {
  if (ep.open_event[c] >= 0) ++log.events[static_cast<size_t>(ep.open_event[c])].duration_samples;
  ++log.counts.samples[static_cast<size_t>(fault)];
}

SINSID_PP_INLINE void CloseEpisode(EpisodeState& ep, size_t c) {
  ep.open_type[c] = -1;
  ep.open_event[c] = -1;
}

/// Configured counteraction of a fault type (PP §5 table); the others are flagged.
SINSID_PP_INLINE Counteraction ActionFor(const PrimaryProcessingConfig& c, FaultType t) {
  switch (t) {
    case FaultType::kSpike: return c.spike.action;
    case FaultType::kStuck: return c.stuck.action;
    case FaultType::kDropout: return c.dropout.action;
    case FaultType::kSaturation: return c.saturation.action;
    default: return Counteraction::kFlagOnly;
  }
}

/// What the log records for a counteraction.
FaultAction ActionOf(Counteraction a);

}  // namespace sinsid::sensor::pp
