// Hard cases: model.
#include "tests/hard_cases/hard_cases.h"

namespace skin::hard {

std::vector<Case> modelCases() {
  return {};
}

}  // namespace skin::hard
