// Occlusion rays against a mesh: a median-split bounding-volume hierarchy.
#include <algorithm>
#include <climits>

#include "core/render/mesh_util.h"

namespace skin {

using namespace mesh_detail;

MeshBvh::MeshBvh(const Mesh& mesh) {
  checkMesh(mesh, "MeshBvh", false);
  triangles_.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles)
    triangles_.push_back({positionOf(mesh, t[0]), positionOf(mesh, t[1]), positionOf(mesh, t[2])});
  const std::size_t count = triangles_.size();
  if (count == 0) return;
  if (count > static_cast<std::size_t>(INT_MAX)) fail("MeshBvh: too many triangles");
  std::vector<Eigen::Vector3d> centroid(count);
  order_.resize(count);
  for (std::size_t i = 0; i < count; ++i) {
    centroid[i] = (triangles_[i][0] + triangles_[i][1] + triangles_[i][2]) / 3.0;
    order_[i] = static_cast<int>(i);
  }

  nodes_.reserve(2 * (count / 2 + 1));
  Node root;
  root.count = static_cast<int>(count);
  nodes_.push_back(root);
  std::vector<int> pending = {0};
  while (!pending.empty()) {
    const auto index = static_cast<std::size_t>(pending.back());
    pending.pop_back();
    const auto first = static_cast<std::size_t>(nodes_[index].first);
    const auto n = static_cast<std::size_t>(nodes_[index].count);
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(kInf), hi = Eigen::Vector3d::Constant(-kInf);
    Eigen::Vector3d clo = lo, chi = hi;
    for (std::size_t i = first; i < first + n; ++i) {
      const auto t = static_cast<std::size_t>(order_[i]);
      for (const auto& p : triangles_[t]) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
      clo = clo.cwiseMin(centroid[t]), chi = chi.cwiseMax(centroid[t]);
    }
    // A hair of padding so that rounding in the slab test cannot miss a face on the boundary.
    const double pad = 1e-9 * (hi - lo).norm() + 1e-12;
    nodes_[index].lo = (lo.array() - pad).matrix();
    nodes_[index].hi = (hi.array() + pad).matrix();
    if (n <= 4) continue;  // leaf

    Eigen::Index axis = 0;
    (chi - clo).maxCoeff(&axis);
    const std::size_t half = n / 2;
    const auto begin = order_.begin() + static_cast<std::ptrdiff_t>(first);
    std::nth_element(begin, begin + static_cast<std::ptrdiff_t>(half),
                     begin + static_cast<std::ptrdiff_t>(n), [&](int a, int b) {
                       const double ca = centroid[static_cast<std::size_t>(a)][axis];
                       const double cb = centroid[static_cast<std::size_t>(b)][axis];
                       return ca < cb || (ca == cb && a < b);  // a strict total order
                     });
    Node left, right;
    left.first = static_cast<int>(first);
    left.count = static_cast<int>(half);
    right.first = static_cast<int>(first + half);
    right.count = static_cast<int>(n - half);
    const int leftIndex = static_cast<int>(nodes_.size());
    nodes_.push_back(left);
    nodes_.push_back(right);
    nodes_[index].left = leftIndex;
    nodes_[index].right = leftIndex + 1;
    nodes_[index].count = 0;
    pending.push_back(leftIndex);
    pending.push_back(leftIndex + 1);
  }
}

bool MeshBvh::occluded(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                       double maxDistanceMm, double epsilonMm) const {
  const double length = direction.norm();
  if (!(length > 0) || !std::isfinite(length) || !origin.allFinite())
    fail("MeshBvh::occluded: the ray needs a finite origin and a non-zero finite direction");
  if (nodes_.empty() || !(maxDistanceMm > epsilonMm)) return false;
  const Eigen::Vector3d d = direction / length;  // distances are along a unit direction
  const Eigen::Vector3d inv = d.cwiseInverse();  // ±inf on axis-parallel components

  auto hitsBox = [&](const Node& node) {
    double t0 = epsilonMm, t1 = maxDistanceMm;
    for (Eigen::Index a = 0; a < 3; ++a) {
      double tn = (node.lo[a] - origin[a]) * inv[a], tf = (node.hi[a] - origin[a]) * inv[a];
      if (tn > tf) std::swap(tn, tf);
      // NaN (origin on a slab of an axis-parallel ray) leaves the interval as it is.
      if (tn > t0) t0 = tn;
      if (tf < t1) t1 = tf;
      if (t0 > t1) return false;
    }
    return true;
  };
  // Möller-Trumbore, both sides (open meshes have no inside).
  auto hitsTriangle = [&](const std::array<Eigen::Vector3d, 3>& tri) {
    const Eigen::Vector3d e1 = tri[1] - tri[0], e2 = tri[2] - tri[0];
    const Eigen::Vector3d p = d.cross(e2);
    const double det = e1.dot(p);
    if (!(std::abs(det) > 1e-15 * e1.norm() * e2.norm())) return false;  // parallel or no area
    const double invDet = 1.0 / det;
    const Eigen::Vector3d s = origin - tri[0];
    const double u = s.dot(p) * invDet;
    if (u < 0 || u > 1) return false;
    const Eigen::Vector3d q = s.cross(e1);
    const double v = d.dot(q) * invDet;
    if (v < 0 || u + v > 1) return false;
    const double t = e2.dot(q) * invDet;
    return t > epsilonMm && t < maxDistanceMm;
  };

  // Median splits keep the depth near log2(n / 4): 64 entries are far more than enough.
  std::array<int, 64> stack;
  std::size_t top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[static_cast<std::size_t>(stack[--top])];
    if (!hitsBox(node)) continue;
    if (node.left < 0) {
      for (int i = node.first; i < node.first + node.count; ++i)
        if (hitsTriangle(triangles_[static_cast<std::size_t>(order_[static_cast<std::size_t>(i)])]))
          return true;
      continue;
    }
    stack[top++] = node.left;
    stack[top++] = node.right;
  }
  return false;
}

}  // namespace skin
