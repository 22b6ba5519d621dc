// EskfT<36> (see eskf_impl.hpp).
#include "eskf_impl.hpp"

namespace sinsid::filter {
template class EskfT<36>;
}  // namespace sinsid::filter
