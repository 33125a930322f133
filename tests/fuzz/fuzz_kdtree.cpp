// The saved kd-tree of a LUT search (the body of a search-*.kdtree cache file) on any bytes: the
// first byte picks one of three fixed point sets (3, 4 and 5 dimensions: both fixed-size trees and
// the dynamic one), the rest is the tree. A tree that loads must search exactly: its answers are
// compared with brute force.
//   SKIN_FUZZ_WRITE_SEEDS=DIR fuzz_kdtree   writes the trees the real writer saves as seeds.
#include <cstdlib>
#include <fstream>
#include <vector>

#include "core/fit/lut_search.h"
#include "tests/fuzz/fuzz_support.h"

namespace {

constexpr int kDims[3] = {3, 4, 5};

// Deterministic points with repeats (ties) and a degenerate last dimension.
std::vector<double> points(int dims) {
  std::vector<double> p;
  std::uint64_t s = 12345;
  for (int i = 0; i < 70; ++i)
    for (int k = 0; k < dims; ++k) {
      s = s * 6364136223846793005ULL + 1442695040888963407ULL;
      p.push_back(k == dims - 1 ? 1.0 : static_cast<double>((s >> 33) % 50) / 7.0);
    }
  return p;
}

void writeSeeds(const char* dir) {
  for (int i = 0; i < 3; ++i) {
    const skin::NearestSearch built(points(kDims[i]), kDims[i], skin::SearchMethod::KdTree);
    std::string bytes(1, static_cast<char>(i));
    built.appendTree(bytes);
    std::ofstream(std::string(dir) + "/tree" + std::to_string(kDims[i]) + "d", std::ios::binary)
        << bytes;
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (const char* dir = std::getenv("SKIN_FUZZ_WRITE_SEEDS")) {
    writeSeeds(dir);
    std::exit(0);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const int dims = kDims[data[0] % 3];
  const std::vector<double> p = points(dims);
  skin::fuzz::expectRejectionOnly([&] {
    const skin::NearestSearch loaded(p, dims, skin::fuzz::asText(data + 1, size - 1));
    const skin::NearestSearch brute(p, dims, skin::SearchMethod::Brute);
    std::vector<double> q(static_cast<std::size_t>(dims));
    for (int t = 0; t < 16; ++t) {
      for (int k = 0; k < dims; ++k) q[static_cast<std::size_t>(k)] = (t * 3 + k * 5) % 9 - 1.0;
      if (loaded.nearest(q.data()) != brute.nearest(q.data())) std::abort();
    }
  });
  return 0;
}
