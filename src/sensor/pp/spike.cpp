// PP §3.3 predictive chi-square test: threshold.
#include "sensor/pp/spike.hpp"

#include "sinsid/sensor/statistics.hpp"

namespace sinsid::sensor::pp {

SpikeParams MakeSpikeParams(const PrimaryProcessingConfig& c, double lambda) {
  SpikeParams s;
  s.enabled = c.spike.enabled;
  // z = e / sigma with sigma2 the EWMA (3.2): sigma2 / var(e) is about
  // chi2_nu / nu with nu = (2 - lambda) / lambda (the EWMA's variance 2 lambda /
  // (2 - lambda) of a Gaussian second moment), so z is Student t_nu, not N(0, 1):
  // PP eq. (3.3). At 50 Hz and 1 s, nu = 99 and the threshold (P_fa 1e-6) 27.2, not 23.9.
  const double nu_scale = (2.0 - lambda) / lambda;
  s.z2 = StudentTSquaredUpperQuantile(c.spike.false_alarm_probability, nu_scale);
  s.z2_fast = c.spike.enabled ? s.z2 : kInf;
  s.max_length = c.spike.max_length_samples;
  return s;
}

}  // namespace sinsid::sensor::pp
