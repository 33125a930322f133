#include "core/util/error.h"

#include <cmath>

namespace skin {

void requireFinite(double value, const char* what) {
  if (std::isnan(value)) fail(what, " is NaN");
  if (std::isinf(value)) fail(what, " is infinite");
}

}  // namespace skin
