#include "core/fit/lut_search.h"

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

std::vector<std::size_t> NearestSearch::nearestAll(const std::vector<double>& queries,
                                                   const JobContext& ctx) const {
  const std::size_t d = static_cast<std::size_t>(dims_);
  if (queries.size() % d != 0)
    fail("nearest search: query buffer is not a whole number of vectors");
  std::vector<std::size_t> out(queries.size() / d);
  parallelFor(
      out.size(),
      [&](std::size_t b, std::size_t e) {
        std::size_t hint = size();  // none yet
        for (std::size_t i = b; i < e; ++i) hint = out[i] = nearestWithHint(&queries[i * d], hint);
      },
      ctx);
  return out;
}

}  // namespace skin
