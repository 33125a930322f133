// Hard cases: color.
#include "tests/hard_cases/hard_cases.h"

namespace skin::hard {

std::vector<Case> colorCases() {
  return {};
}

}  // namespace skin::hard
