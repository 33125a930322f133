#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>

#include "core/fit/kdtree.h"
#include "core/util/error.h"
#include "core/util/memory.h"

namespace skin::kdtree {

namespace {

template <class T>
void put(std::string& out, T value) {
  out.append(reinterpret_cast<const char*>(&value), sizeof(T));
}

// Reads save()'s bytes; every read is bounds-checked.
struct Reader {
  std::string_view bytes;
  std::size_t at = 0;
  template <class T>
  T get() {
    if (bytes.size() - at < sizeof(T)) fail("the saved kd-tree is truncated");
    T value;
    std::memcpy(&value, bytes.data() + at, sizeof(T));
    at += sizeof(T);
    return value;
  }
};

template <int Dim>
using Node = typename Index<Dim>::Node;

template <int Dim>
bool isLeaf(const Node<Dim>* n) {
  return n->child1 == nullptr && n->child2 == nullptr;
}

template <int Dim>
void countNodes(const Node<Dim>* n, std::uint64_t& count) {
  ++count;
  if (!isLeaf<Dim>(n)) {
    countNodes<Dim>(n->child1, count);
    countNodes<Dim>(n->child2, count);
  }
}

template <int Dim>
void saveNode(std::string& out, const Node<Dim>* n) {
  if (isLeaf<Dim>(n)) {
    put<std::uint8_t>(out, 0);
    put<std::uint32_t>(out, static_cast<std::uint32_t>(n->node_type.lr.left));
    put<std::uint32_t>(out, static_cast<std::uint32_t>(n->node_type.lr.right));
    return;
  }
  put<std::uint8_t>(out, 1);
  put<std::uint32_t>(out, static_cast<std::uint32_t>(n->node_type.sub.divfeat));
  put<double>(out, n->node_type.sub.divlow);
  put<double>(out, n->node_type.sub.divhigh);
  saveNode<Dim>(out, n->child1);
  saveNode<Dim>(out, n->child2);
}

template <int Dim>
Node<Dim>* loadNode(Index<Dim>& index, const PointCloud& cloud, Reader& r, std::size_t& next,
                    std::size_t& made, std::uint64_t limit, int depth) {
  if (depth > 128 || made >= limit) fail("the saved kd-tree is malformed (too deep)");
  Node<Dim>* node = index.pool.template allocate<Node<Dim>>();
  ++made;
  const auto kind = r.get<std::uint8_t>();
  if (kind == 0) {
    const std::size_t left = r.get<std::uint32_t>(), right = r.get<std::uint32_t>();
    if (left != next || right < left || right > index.vAcc.size() || right - left > kLeafSize)
      fail("the saved kd-tree has a malformed leaf");
    node->child1 = node->child2 = nullptr;
    node->node_type.lr.left = left;
    node->node_type.lr.right = right;
    next = right;
    return node;
  }
  if (kind != 1) fail("the saved kd-tree has a node of unknown kind ", int{kind});
  const auto feature = r.get<std::uint32_t>();
  const double low = r.get<double>(), high = r.get<double>();
  if (feature >= static_cast<std::uint32_t>(cloud.dims) || !(low <= high))
    fail("the saved kd-tree has a malformed split");
  node->node_type.sub.divfeat = static_cast<int>(feature);
  node->node_type.sub.divlow = low;
  node->node_type.sub.divhigh = high;
  node->child1 = loadNode<Dim>(index, cloud, r, next, made, limit, depth + 1);
  node->child2 = loadNode<Dim>(index, cloud, r, next, made, limit, depth + 1);
  return node;
}

struct Box {
  double low[16], high[16];  // NearestSearch allows at most 16 dimensions
};

// The search skips the far side of a split by the distance to the split's bound on that side,
// which is a lower bound only if every point below the split is at most divlow and every point
// above at least divhigh in its dimension: checked for every split over the actual points.
template <int Dim>
Box checkNode(const Index<Dim>& index, const PointCloud& cloud, const Node<Dim>* node) {
  const std::size_t d = static_cast<std::size_t>(cloud.dims);
  Box box;
  std::fill_n(box.low, d, std::numeric_limits<double>::infinity());
  std::fill_n(box.high, d, -std::numeric_limits<double>::infinity());
  if (isLeaf<Dim>(node)) {
    for (std::size_t i = node->node_type.lr.left; i < node->node_type.lr.right; ++i)
      for (std::size_t k = 0; k < d; ++k) {
        const double v = cloud.kdtree_get_pt(index.vAcc[i], k);
        box.low[k] = std::min(box.low[k], v);
        box.high[k] = std::max(box.high[k], v);
      }
    return box;
  }
  const Box below = checkNode<Dim>(index, cloud, node->child1),
            above = checkNode<Dim>(index, cloud, node->child2);
  const auto f = static_cast<std::size_t>(node->node_type.sub.divfeat);
  if (below.high[f] > node->node_type.sub.divlow || above.low[f] < node->node_type.sub.divhigh)
    fail("a split of the saved kd-tree does not separate the points under it");
  for (std::size_t k = 0; k < d; ++k) {
    box.low[k] = std::min(below.low[k], above.low[k]);
    box.high[k] = std::max(below.high[k], above.high[k]);
  }
  return box;
}

}  // namespace

// Layout: point count (u64), dimensions (u32), leaf size (u64), the root box (low, high per
// dimension, f64), the point order (u32 each), the node count (u64), then the nodes in
// preorder: a leaf is 0 (u8), its first and end positions (u32); a split is 1 (u8), its
// dimension (u32), the highest coordinate below it and the lowest above it (f64).
template <int Dim>
void save(const Index<Dim>& index, const PointCloud& cloud, std::string& out) {
  put<std::uint64_t>(out, index.m_size);
  put<std::uint32_t>(out, static_cast<std::uint32_t>(cloud.dims));
  put<std::uint64_t>(out, index.m_leaf_max_size);
  for (int k = 0; k < cloud.dims; ++k) {
    put<double>(out, index.root_bbox[static_cast<std::size_t>(k)].low);
    put<double>(out, index.root_bbox[static_cast<std::size_t>(k)].high);
  }
  for (std::size_t v : index.vAcc) put<std::uint32_t>(out, static_cast<std::uint32_t>(v));
  std::uint64_t nodes = 0;
  countNodes<Dim>(index.root_node, nodes);
  put<std::uint64_t>(out, nodes);
  saveNode<Dim>(out, index.root_node);
}

template <int Dim>
void load(Index<Dim>& index, const PointCloud& cloud, std::string_view bytes) {
  Reader r{bytes};
  const std::size_t n = cloud.kdtree_get_point_count(), d = static_cast<std::size_t>(cloud.dims);
  const auto count = r.get<std::uint64_t>();
  const auto dims = r.get<std::uint32_t>();
  const auto leaf = r.get<std::uint64_t>();
  if (count != n || dims != d || leaf != kLeafSize)
    fail("the saved kd-tree is over ", count, " points of ", dims, " values with leaves of ", leaf,
         ", not ", n, " of ", d, " with leaves of ", kLeafSize);
  if constexpr (Dim < 0) index.root_bbox.resize(d);
  for (std::size_t k = 0; k < d; ++k) {
    index.root_bbox[k].low = r.get<double>();
    index.root_bbox[k].high = r.get<double>();
    if (!(index.root_bbox[k].low <= index.root_bbox[k].high))
      fail("the saved kd-tree's root box is empty in dimension ", k);
  }
  resizeLarge(index.vAcc, n);
  std::vector<bool> seen(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t v = r.get<std::uint32_t>();
    if (v >= n || seen[v]) fail("the saved kd-tree's point order is not a permutation");
    seen[v] = true;
    index.vAcc[i] = v;
  }
  const auto nodes = r.get<std::uint64_t>();
  if (nodes == 0 || nodes > 2 * n + 1) fail("the saved kd-tree has ", nodes, " nodes");
  std::size_t next = 0, made = 0;
  index.root_node = loadNode<Dim>(index, cloud, r, next, made, nodes, 0);
  if (next != n || made != nodes || r.at != bytes.size())
    fail("the saved kd-tree's nodes do not cover its points exactly once");
  const Box all = checkNode<Dim>(index, cloud, index.root_node);
  for (std::size_t k = 0; k < d; ++k)
    if (all.low[k] < index.root_bbox[k].low || all.high[k] > index.root_bbox[k].high)
      fail("the saved kd-tree's root box does not hold every point");
  index.m_size = index.m_size_at_index_build = n;
}

template void save<3>(const Index<3>&, const PointCloud&, std::string&);
template void save<4>(const Index<4>&, const PointCloud&, std::string&);
template void save<-1>(const Index<-1>&, const PointCloud&, std::string&);
template void load<3>(Index<3>&, const PointCloud&, std::string_view);
template void load<4>(Index<4>&, const PointCloud&, std::string_view);
template void load<-1>(Index<-1>&, const PointCloud&, std::string_view);

}  // namespace skin::kdtree
