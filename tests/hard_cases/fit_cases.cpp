// Hard cases: fit.
#include "tests/hard_cases/hard_cases.h"

namespace skin::hard {

std::vector<Case> fitCases() {
  return {};
}

}  // namespace skin::hard
