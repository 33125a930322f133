#pragma once
// Bench: what a whole capture session costs against the emulated rig — the two-light protocol on
// nine cameras, software against hardware trigger, JPEG against RAW+JPEG: session time, the
// trigger spread, verification time and the files verified.
#include <vector>

#include "core/bench/bench.h"

namespace skin::capture {

std::vector<bench::Case> benchCases();

}  // namespace skin::capture
