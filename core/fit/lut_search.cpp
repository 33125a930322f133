#include "core/fit/lut_search.h"

#include <algorithm>
#include <cstdint>
#include <limits>
#include <nanoflann.hpp>

#include "core/util/error.h"

namespace skin {

namespace {

struct PointCloud {
  const std::vector<double>* points;
  int dims;
  std::size_t kdtree_get_point_count() const {
    return points->size() / static_cast<std::size_t>(dims);
  }
  double kdtree_get_pt(std::size_t i, std::size_t d) const {
    return (*points)[i * static_cast<std::size_t>(dims) + d];
  }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};

}  // namespace

// The tree behind one virtual call per query. Fixed dimensions (3: CIELAB, 4: CIELAB + blue)
// let nanoflann keep its per-query distance vector on the stack and unroll the metric; the
// dynamic form allocates on every query.
struct NearestSearch::Tree {
  virtual ~Tree() = default;
  virtual void find(nanoflann::KNNResultSet<double, std::size_t>& result,
                    const double* q) const = 0;
};

namespace {

template <int Dim>
struct TreeImpl final : NearestSearch::Tree {
  PointCloud cloud;
  nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, PointCloud>, PointCloud,
                                      Dim, std::size_t>
      index;
  TreeImpl(const std::vector<double>* p, int dims)
      : cloud{p, dims}, index(dims, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {}
  void find(nanoflann::KNNResultSet<double, std::size_t>& result, const double* q) const override {
    index.findNeighbors(result, q, nanoflann::SearchParams(32, 0.0f));
  }
};

std::unique_ptr<NearestSearch::Tree> makeTree(const std::vector<double>* p, int dims) {
  if (dims == 3) return std::make_unique<TreeImpl<3>>(p, dims);
  if (dims == 4) return std::make_unique<TreeImpl<4>>(p, dims);
  return std::make_unique<TreeImpl<-1>>(p, dims);
}

}  // namespace

SearchMethod parseSearchMethod(std::string_view s) {
  if (s == "kdtree") return SearchMethod::KdTree;
  if (s == "brute") return SearchMethod::Brute;
  fail("search method '", s, "': expected kdtree or brute");
}

NearestSearch::NearestSearch(std::vector<double> points, int dims, SearchMethod method)
    : points_(std::move(points)), dims_(dims), method_(method) {
  if (dims_ < 1 || dims_ > 16) fail("nearest search: ", dims_, " dimensions is not supported");
  if (points_.empty() || points_.size() % static_cast<std::size_t>(dims_) != 0)
    fail("nearest search: need a non-empty point set of ", dims_, "-vectors");
  if (method_ == SearchMethod::KdTree) tree_ = makeTree(&points_, dims_);
}

NearestSearch::~NearestSearch() = default;

std::size_t NearestSearch::nearest(const double* q, double* squaredDistance) const {
  std::size_t best = 0;
  double bestD = std::numeric_limits<double>::infinity();
  if (tree_) {
    nanoflann::KNNResultSet<double, std::size_t> result(1);
    result.init(&best, &bestD);
    tree_->find(result, q);
  } else {
    const std::size_t n = size(), d = static_cast<std::size_t>(dims_);
    for (std::size_t i = 0; i < n; ++i) {
      const double* p = &points_[i * d];
      double s = 0;
      for (std::size_t k = 0; k < d; ++k) {
        const double diff = q[k] - p[k];
        s += diff * diff;
      }
      if (s < bestD) {
        bestD = s;
        best = i;
      }
    }
  }
  if (squaredDistance) *squaredDistance = bestD;
  return best;
}

std::size_t NearestSearch::nearestWithHint(const double* q, std::size_t hint,
                                           double* squaredDistance) const {
  if (!tree_ || hint >= size()) return nearest(q, squaredDistance);
  const std::size_t d = static_cast<std::size_t>(dims_);
  double bound = 0;
  for (std::size_t k = 0; k < d; ++k) {
    const double diff = q[k] - points_[hint * d + k];
    bound += diff * diff;
  }
  std::size_t best = hint;
  double bestD = bound;
  nanoflann::KNNResultSet<double, std::size_t> result(1);
  result.init(&best, &bestD);
  // init() resets the worst distance to +inf; restore the hint as the bound to beat.
  best = hint;
  bestD = bound;
  tree_->find(result, q);
  if (squaredDistance) *squaredDistance = bestD;
  return best;
}

namespace {

// Spreads the low 8 bits of v to every fourth bit (bit k goes to bit 4k).
std::uint32_t spreadBy4(std::uint32_t v) {
  std::uint32_t r = 0;
  for (int k = 0; k < 8; ++k) r |= ((v >> k) & 1u) << (4 * k);
  return r;
}

// The queries in Z order (Morton code of their first four coordinates on a 256-level grid over
// the queries' bounding box): consecutive queries are then near each other in feature space
// whatever the image looks like, so the previous hit is a tight bound and the tree nodes it
// walks are still in cache. Two 16-bit counting-sort passes, stable, so the order is
// deterministic.
std::vector<std::uint32_t> zOrder(const std::vector<double>& queries, std::size_t d) {
  const std::size_t n = queries.size() / d, used = std::min<std::size_t>(d, 4);
  double lo[4] = {0, 0, 0, 0}, scale[4] = {0, 0, 0, 0};
  for (std::size_t k = 0; k < used; ++k) {
    double mn = std::numeric_limits<double>::infinity(), mx = -mn;
    for (std::size_t i = 0; i < n; ++i) {
      mn = std::min(mn, queries[i * d + k]);
      mx = std::max(mx, queries[i * d + k]);
    }
    lo[k] = mn;
    scale[k] = mx > mn ? 255.999 / (mx - mn) : 0.0;
  }
  std::uint32_t table[256];
  for (std::uint32_t v = 0; v < 256; ++v) table[v] = spreadBy4(v);
  std::vector<std::uint32_t> keys(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t key = 0;
    for (std::size_t k = 0; k < used; ++k) {
      const double cell = (queries[i * d + k] - lo[k]) * scale[k];
      key |= table[static_cast<std::uint32_t>(std::clamp(cell, 0.0, 255.0))] << k;
    }
    keys[i] = key;
  }
  std::vector<std::uint32_t> order(n), pass(n);
  for (std::size_t i = 0; i < n; ++i) pass[i] = static_cast<std::uint32_t>(i);
  std::vector<std::size_t> count(65537);
  for (int shift : {0, 16}) {
    std::fill(count.begin(), count.end(), 0);
    for (std::size_t i = 0; i < n; ++i) ++count[((keys[pass[i]] >> shift) & 0xffffu) + 1];
    for (std::size_t b = 1; b < count.size(); ++b) count[b] += count[b - 1];
    for (std::size_t i = 0; i < n; ++i)
      order[count[(keys[pass[i]] >> shift) & 0xffffu]++] = pass[i];
    std::swap(order, pass);
  }
  return pass;
}

}  // namespace

std::vector<std::size_t> NearestSearch::nearestAll(const std::vector<double>& queries,
                                                   const JobContext& ctx) const {
  const std::size_t d = static_cast<std::size_t>(dims_);
  if (queries.size() % d != 0)
    fail("nearest search: query buffer is not a whole number of vectors");
  std::vector<std::size_t> out(queries.size() / d);
  if (out.size() > std::numeric_limits<std::uint32_t>::max())
    fail("nearest search: ", out.size(), " queries in one batch is too many");
  if (!tree_) {  // brute force: the reference path, in image order
    parallelFor(
        out.size(),
        [&](std::size_t b, std::size_t e) {
          for (std::size_t i = b; i < e; ++i) out[i] = nearest(&queries[i * d]);
        },
        ctx);
    return out;
  }
  const std::vector<std::uint32_t> order = zOrder(queries, d);
  parallelFor(
      out.size(),
      [&](std::size_t b, std::size_t e) {
        std::size_t hint = size();  // none yet
        const double* previous = nullptr;
        for (std::size_t i = b; i < e; ++i) {
          const double* q = &queries[order[i] * d];
          // A repeated colour (flat regions, quantised input) has the answer already.
          if (!previous || !std::equal(q, q + d, previous)) hint = nearestWithHint(q, hint);
          out[order[i]] = hint;
          previous = q;
        }
      },
      ctx);
  return out;
}

}  // namespace skin
