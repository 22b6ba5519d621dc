#include "sinsid/sim/error_models.hpp"

namespace sinsid::sim {
namespace {
uint64_t SplitMix64(uint64_t x) {  // Steele, Lea, Flood 2014
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
}  // namespace

uint64_t StreamSeed(uint64_t scenario_seed, std::string_view source, uint64_t index) {
  uint64_t h = 0xcbf29ce484222325ull;  // FNV-1a 64
  for (char c : source) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001b3ull;
  }
  return SplitMix64(SplitMix64(scenario_seed) ^ SplitMix64(h + index));
}

}  // namespace sinsid::sim
