#include "core/fit/lut_search.h"

#include <algorithm>
#include <cstdint>
#include <limits>
#include <mutex>

#include "core/fit/kdtree.h"
#include "core/util/error.h"
#include "core/util/memory.h"

namespace skin {

// The tree behind one virtual call per query, specialised for the dimension (kdtree.h).
struct NearestSearch::Tree {
  // nanoflann's result set for one neighbour, choosing as brute force does: the least squared
  // distance and, among equal ones, the lowest index. nanoflann offers a point only if its
  // distance is below worstDist() and skips a subtree whose lower bound (summed incrementally,
  // so a few ulps off) is above it; the bound handed out is the best distance loosened by 2⁻⁴⁰
  // relative and the least subnormal, so that neither a tie nor such a rounding can skip a
  // candidate, and addPoint() keeps only a strictly nearer point or an equal one of lower index.
  class Best {
   public:
    Best(std::size_t i, double d) { set(i, d); }
    double worstDist() const { return bound_; }
    bool full() const { return true; }
    bool addPoint(double d, std::size_t i) {
      if (d < bestD_ || (d == bestD_ && i < best_)) set(i, d);
      return true;
    }
    std::size_t index() const { return best_; }
    double squaredDistance() const { return bestD_; }

   private:
    void set(std::size_t i, double d) {
      best_ = i;
      bestD_ = d;
      bound_ = d + d * 0x1p-40 + std::numeric_limits<double>::denorm_min();
    }
    std::size_t best_ = 0;
    double bestD_ = 0, bound_ = 0;
  };

  virtual ~Tree() = default;
  virtual void find(Best& result, const double* q) const = 0;
  virtual void save(std::string& out) const = 0;
};

namespace {

template <int Dim>
struct TreeImpl final : NearestSearch::Tree {
  kdtree::PointCloud cloud;
  kdtree::Index<Dim> index;
  TreeImpl(const std::vector<double>* p, int dims, const std::string_view* saved)
      : cloud{p, dims},
        index(dims, cloud,
              nanoflann::KDTreeSingleIndexAdaptorParams(
                  kdtree::kLeafSize,
                  saved ? nanoflann::KDTreeSingleIndexAdaptorFlags::SkipInitialBuildIndex
                        : nanoflann::KDTreeSingleIndexAdaptorFlags::None)) {
    if (saved) kdtree::load<Dim>(index, cloud, *saved);
  }
  void find(Best& result, const double* q) const override {
    index.findNeighbors(result, q, nanoflann::SearchParams(32, 0.0f));
  }

  void save(std::string& out) const override { kdtree::save<Dim>(index, cloud, out); }
};

std::unique_ptr<NearestSearch::Tree> makeTree(const std::vector<double>* p, int dims,
                                              const std::string_view* saved = nullptr) {
  if (dims == 3) return std::make_unique<TreeImpl<3>>(p, dims, saved);
  if (dims == 4) return std::make_unique<TreeImpl<4>>(p, dims, saved);
  return std::make_unique<TreeImpl<-1>>(p, dims, saved);
}

}  // namespace

SearchMethod parseSearchMethod(std::string_view s) {
  if (s == "kdtree") return SearchMethod::KdTree;
  if (s == "brute") return SearchMethod::Brute;
  fail("search method '", s, "': expected kdtree or brute");
}

void NearestSearch::requireValidPoints() const {
  if (dims_ < 1 || dims_ > 16) fail("nearest search: ", dims_, " dimensions is not supported");
  if (points_.empty() || points_.size() % static_cast<std::size_t>(dims_) != 0)
    fail("nearest search: need a non-empty point set of ", dims_, "-vectors");
  if (points_.size() / static_cast<std::size_t>(dims_) > std::numeric_limits<std::uint32_t>::max())
    fail("nearest search: ", points_.size() / static_cast<std::size_t>(dims_),
         " points is too many");
}

NearestSearch::NearestSearch(std::vector<double> points, int dims, SearchMethod method)
    : points_(std::move(points)), dims_(dims), method_(method) {
  requireValidPoints();
  if (method_ == SearchMethod::KdTree) tree_ = makeTree(&points_, dims_);
}

NearestSearch::NearestSearch(std::vector<double> points, int dims, std::string_view savedTree)
    : points_(std::move(points)), dims_(dims), method_(SearchMethod::KdTree) {
  requireValidPoints();
  tree_ = makeTree(&points_, dims_, &savedTree);
}

void NearestSearch::appendTree(std::string& out) const {
  if (!tree_) fail("nearest search: brute force has no tree to save");
  tree_->save(out);
}

NearestSearch::~NearestSearch() = default;

std::size_t NearestSearch::nearest(const double* q, double* squaredDistance) const {
  std::size_t best = 0;
  double bestD = std::numeric_limits<double>::infinity();
  if (tree_) {
    Tree::Best result(best, bestD);
    tree_->find(result, q);
    best = result.index();
    bestD = result.squaredDistance();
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
  // A hint at an infinite or undefined distance bounds nothing; brute force's answer is then
  // the first point, where nearest() starts.
  if (!(bound < std::numeric_limits<double>::infinity())) return nearest(q, squaredDistance);
  Tree::Best result(hint, bound);
  tree_->find(result, q);
  if (squaredDistance) *squaredDistance = result.squaredDistance();
  return result.index();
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
  double lo[4] = {0, 0, 0, 0}, hi[4] = {0, 0, 0, 0}, scale[4] = {0, 0, 0, 0};
  for (std::size_t k = 0; k < used; ++k) {
    lo[k] = std::numeric_limits<double>::infinity();
    hi[k] = -lo[k];
  }
  std::mutex merge;
  parallelFor(n, [&](std::size_t b, std::size_t e) {
    double clo[4], chi[4];
    std::copy_n(lo, 4, clo);
    std::copy_n(hi, 4, chi);
    for (std::size_t i = b; i < e; ++i)
      for (std::size_t k = 0; k < used; ++k) {
        clo[k] = std::min(clo[k], queries[i * d + k]);
        chi[k] = std::max(chi[k], queries[i * d + k]);
      }
    std::lock_guard lock(merge);
    for (std::size_t k = 0; k < used; ++k) {
      lo[k] = std::min(lo[k], clo[k]);
      hi[k] = std::max(hi[k], chi[k]);
    }
  });
  for (std::size_t k = 0; k < used; ++k) scale[k] = hi[k] > lo[k] ? 255.999 / (hi[k] - lo[k]) : 0.0;
  std::uint32_t table[256];
  for (std::uint32_t v = 0; v < 256; ++v) table[v] = spreadBy4(v);
  std::vector<std::uint32_t> keys = largeVector<std::uint32_t>(n);
  parallelFor(n, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      std::uint32_t key = 0;
      for (std::size_t k = 0; k < used; ++k) {
        const double cell = (queries[i * d + k] - lo[k]) * scale[k];
        key |= table[static_cast<std::uint32_t>(std::clamp(cell, 0.0, 255.0))] << k;
      }
      keys[i] = key;
    }
  });
  std::vector<std::uint32_t> order = largeVector<std::uint32_t>(n),
                             pass = largeVector<std::uint32_t>(n);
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

std::vector<std::uint32_t> NearestSearch::searchOrder(const std::vector<double>& queries,
                                                      int dims) {
  if (dims < 1 || queries.size() % static_cast<std::size_t>(dims) != 0)
    fail("nearest search: query buffer is not a whole number of vectors");
  const std::size_t d = static_cast<std::size_t>(dims);
  if (queries.size() / d > std::numeric_limits<std::uint32_t>::max())
    fail("nearest search: ", queries.size() / d, " queries in one batch is too many");
  return zOrder(queries, d);
}

std::vector<std::size_t> NearestSearch::nearestAll(
    const std::vector<double>& queries, const JobContext& ctx,
    const std::vector<std::uint32_t>* visitOrder) const {
  const std::size_t d = static_cast<std::size_t>(dims_);
  if (queries.size() % d != 0)
    fail("nearest search: query buffer is not a whole number of vectors");
  std::vector<std::size_t> out = largeVector<std::size_t>(queries.size() / d);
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
  const std::vector<std::uint32_t> computed =
      visitOrder ? std::vector<std::uint32_t>() : zOrder(queries, d);
  const std::vector<std::uint32_t>& order = visitOrder ? *visitOrder : computed;
  if (order.size() != out.size())
    fail("nearest search: the visiting order has ", order.size(), " entries for ", out.size(),
         " queries");
  parallelFor(
      out.size(),
      [&](std::size_t b, std::size_t e) {
        // The queries are copied in visiting order a block at a time, then searched: read in Z
        // order from the caller's buffer, each query would be a cache and TLB miss stalling its
        // own search, whereas the copy loop has many such misses in flight at once.
        constexpr std::size_t kBlock = 1024;
        std::vector<double> block(kBlock * d);
        double previous[16] = {};  // dims_ ≤ 16 (constructor)
        bool first = true;
        std::size_t hint = size();  // none yet
        for (std::size_t i0 = b; i0 < e; i0 += kBlock) {
          const std::size_t n = std::min(kBlock, e - i0);
          for (std::size_t j = 0; j < n; ++j)
            std::copy_n(&queries[order[i0 + j] * d], d, &block[j * d]);
          for (std::size_t j = 0; j < n; ++j) {
            const double* q = &block[j * d];
            // A repeated colour (flat regions, quantised input) has the answer already.
            if (first || !std::equal(q, q + d, previous)) hint = nearestWithHint(q, hint);
            out[order[i0 + j]] = hint;
            std::copy_n(q, d, previous);
            first = false;
          }
        }
      },
      ctx);
  return out;
}

}  // namespace skin
