// Both spectral table parsers (CSV and CGATS) on the same bytes.
#include "core/spectral/table_io.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text = skin::fuzz::asText(data, size);
  skin::fuzz::expectRejectionOnly([&] { (void)skin::parseCsvTable(text, "input.csv"); });
  skin::fuzz::expectRejectionOnly([&] { (void)skin::parseCgatsTable(text, "input.cgats"); });
  return 0;
}
