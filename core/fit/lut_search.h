#pragma once
// Exact nearest-neighbour search of per-pixel feature vectors among LUT entries (paper §4.3):
// a kd-tree (nanoflann) or brute force, both in double with the same squared-L2 distance so that
// they return identical entries.
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/jobs/job.h"

namespace skin {

enum class SearchMethod { KdTree, Brute };
SearchMethod parseSearchMethod(std::string_view);  // "kdtree" | "brute"

class NearestSearch {
 public:
  // points: count × dims, row-major; weights scale each dimension before the distance.
  NearestSearch(std::vector<double> points, int dims, SearchMethod method);
  // A kd-tree search over points whose tree is read from savedTree (appendTree's bytes) instead
  // of built. Throws skin::Error if the bytes are malformed or are not a tree over exactly these
  // points: every split is checked against the points under it and the root box against all of
  // them, so a tree that loads searches exactly.
  NearestSearch(std::vector<double> points, int dims, std::string_view savedTree);
  ~NearestSearch();
  NearestSearch(const NearestSearch&) = delete;
  NearestSearch& operator=(const NearestSearch&) = delete;

  // Index of the nearest point to query (dims values), and its squared distance.
  std::size_t nearest(const double* query, double* squaredDistance = nullptr) const;
  // The same answer, searched with the distance to point `hint` as the initial bound: neighbouring
  // pixels have similar colours, so the previous pixel's hit prunes most of the tree. Exact: a
  // point is only replaced by a strictly nearer one, or an equally near one of lower index (brute
  // force's choice among ties).
  std::size_t nearestWithHint(const double* query, std::size_t hint,
                              double* squaredDistance = nullptr) const;
  // Batch over `count` queries (count × dims), on all cores; results per query. The kd-tree
  // visits the queries in searchOrder(queries, dims), which a caller that has the queries before
  // the tree (its build takes one core) may compute meanwhile and pass as `visitOrder`.
  std::vector<std::size_t> nearestAll(const std::vector<double>& queries,
                                      const JobContext& ctx = {},
                                      const std::vector<std::uint32_t>* visitOrder = nullptr) const;
  // Z order of the queries over their bounding box: consecutive queries are near each other in
  // feature space. Deterministic.
  static std::vector<std::uint32_t> searchOrder(const std::vector<double>& queries, int dims);

  // The kd-tree (its point order and nodes, in this machine's byte order) appended to out; a
  // kd-tree search only.
  void appendTree(std::string& out) const;

  int dims() const { return dims_; }
  const std::vector<double>& points() const { return points_; }
  std::size_t size() const { return points_.size() / static_cast<std::size_t>(dims_); }
  SearchMethod method() const { return method_; }

 public:
  struct Tree;  // the kd-tree, specialised for the dimension (lut_search.cpp)

 private:
  std::vector<double> points_;
  int dims_;
  SearchMethod method_;
  std::unique_ptr<Tree> tree_;
  void requireValidPoints() const;
};

}  // namespace skin
