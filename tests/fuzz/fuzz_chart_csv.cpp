// readChartCsv on any bytes: the 24 patches of a ColorChecker as index,r,g,b lines.
#include "core/calib/chart.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = skin::fuzz::writeScratch("chart.csv", skin::fuzz::asText(data, size));
  skin::fuzz::expectRejectionOnly([&] { (void)skin::readChartCsv(path).toCsv(); });
  return 0;
}
