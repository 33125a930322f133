// Hard cases: calib.
#include "tests/hard_cases/hard_cases.h"

namespace skin::hard {

std::vector<Case> calibCases() {
  return {};
}

}  // namespace skin::hard
