#pragma once
// Named, unit-carrying parameters of the replay that identification may
// change. A parameter name is SENSOR.AXIS.QUANTITY:
//   SENSOR   gyro | accel | gnss
//   AXIS     x | y | z (sensor axis), or all (one value shared by the three axes)
//   QUANTITY with its edge unit in the name, e.g. drift_tau_s, bias_sigma_ug.
// Values are always in the edge unit of the name (deg/h, ug, ppm, arcsec, s);
// the conversion to the SI fields of ReplayConfig happens here only.
//
// The optimizers work in solver coordinates u (a transform of the value):
//   log:    u = ln(value)          (tau, sigma, noise densities: positive, scale-free)
//   linear: u = value / typical    (biases, scale factors, misalignments, ...)
// so that unit steps in u are comparable across parameters.
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sinsid/core/status.hpp"
#include "sinsid/replay/replay.hpp"

namespace sinsid::ident {

enum class Transform { kLinear, kLog };

/// Stochastic parameters (noise model: tau, sigma, random walks, GNSS noise)
/// are identified by the innovation likelihood; deterministic ones (biases,
/// scale factors, misalignments, thermal terms, lever arm, time offset) by
/// residual least squares.
enum class ParamClass { kStochastic, kDeterministic };

/// What one name refers to, before it is bound to a starting value.
struct ParameterDef {
  std::string name;       ///< SENSOR.AXIS.QUANTITY
  std::string unit;       ///< edge unit, e.g. "deg/h"
  std::string description;
  Transform transform = Transform::kLinear;
  ParamClass cls = ParamClass::kDeterministic;
  double lower = 0, upper = 0;  ///< default bounds (edge unit)
  double typical = 1;           ///< linear transform scale (edge unit)
  /// Default 1-sigma prior around the factory value (edge unit; relative,
  /// i.e. the sigma of ln value, for log parameters).
  double prior_sigma = 0;
  /// Optional extra hold threshold: held when the posterior sigma exceeds it
  /// (edge unit; relative for log parameters); 0 = only the information-gain
  /// rule of the workflow.
  double hold_sigma = 0;
  int axis = 0;           ///< 0..2, or 3 for "all"
  int quantity = 0;       ///< internal quantity code
};

/// Resolve a name; errors list the valid spellings.
Expected<ParameterDef> LookupParameter(const std::string& name);
/// Every valid name (for --help and the schema documentation test).
std::vector<ParameterDef> AllParameterDefs();

/// Value of the parameter in `c` (edge unit; "all" returns the mean of the three axes).
double GetValue(const ParameterDef& p, const replay::ReplayConfig& c);
/// Set the value (edge unit; "all" sets the three axes).
void SetValue(const ParameterDef& p, double value, replay::ReplayConfig* c);

/// True for the turn-on bias quantities (gyro/accel *.turn_on_bias_*).
bool IsTurnOnBias(const ParameterDef& p);

/// Stated 1-sigma of the factory value in `c` (calibration KEY_sigma; edge
/// unit), or < 0 when the config states none (or the quantity has no such key).
double StatedSigma(const ParameterDef& p, const replay::ReplayConfig& c);
/// Write a stated sigma (edge unit) next to the value (calibration quantities only).
void SetStatedSigma(const ParameterDef& p, double sigma, replay::ReplayConfig* c);

struct Prior {
  double value = 0;   ///< edge unit
  double sigma = 0;   ///< edge unit (> 0)
  std::string source; ///< "factory" (config KEY_sigma), "default", "allan", "config"
};

/// A parameter bound to the problem: starting (factory) value, bounds, prior,
/// and whether it is shared by all drives or has one value per drive.
struct Parameter {
  ParameterDef def;
  double factory = 0;    ///< value in the starting config (edge unit)
  double lower = 0, upper = 0;
  std::optional<Prior> prior;
  bool per_drive = false;
};

/// Solver coordinate <-> value (edge unit).
double ToSolver(const Parameter& p, double value);
double FromSolver(const Parameter& p, double u);
/// d value / d u at u.
double ValuePerSolverUnit(const Parameter& p, double u);

/// Parse "name[,name...]" with optional suffix ":per_drive" or ":shared" per name; also
/// accepts the group shortcuts "stochastic", "gm" (the four shared Gauss-Markov
/// parameters), "biases", "scale_factors", "misalignments". Rejects duplicates
/// and overlaps (gyro.all.X together with gyro.x.X).
Expected<std::vector<std::string>> ExpandParameterList(const std::string& list);

/// Bind names to a starting config: factory = value in `start`, default bounds
/// (bounds widened to contain the factory value), and a prior around the
/// factory value: its stated sigma in `start`, else the default prior_sigma.
/// A parameter is per drive only when named with ":per_drive".
Expected<std::vector<Parameter>> BindParameters(const std::vector<std::string>& names,
                                                const replay::ReplayConfig& start);

/// JSON overrides of a parameter set: {"NAME": {"lower":..,"upper":..,
/// "prior": {"value":..,"sigma":..,"source":..}, "per_drive": bool,
/// "hold_sigma": .. (edge unit, relative for log parameters)}} (keys
/// optional; unknown keys are errors naming them). Also reads noise-priors.json
/// written by `sinsid allan` ({"priors": {"NAME": {"value","sigma"}}}).
Status ApplyParameterOverrides(const nlohmann::json& j, const std::string& where, std::vector<Parameter>* params);

}  // namespace sinsid::ident
