// EskfT<33> (see eskf_impl.hpp).
#include "eskf_impl.hpp"

namespace sinsid::filter {
template class EskfT<33>;
}  // namespace sinsid::filter
