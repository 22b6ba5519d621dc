// EskfT<21> (see eskf_impl.hpp).
#include "eskf_impl.hpp"

namespace sinsid::filter {
template class EskfT<21>;
}  // namespace sinsid::filter
