// EskfT<15> (see eskf_impl.hpp).
#include "eskf_impl.hpp"

namespace sinsid::filter {
template class EskfT<15>;
}  // namespace sinsid::filter
