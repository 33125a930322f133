#include "hardware/runtime_info.h"

#include <QtGlobal>

namespace skin::hardware {

std::string qtRuntimeVersion() {
  return qVersion();
}

}  // namespace skin::hardware
