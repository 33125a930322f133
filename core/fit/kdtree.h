#pragma once
// The nanoflann kd-tree behind NearestSearch (lut_search.cpp) and its saved form (kdtree_io.cpp).
// They are two translation units so that GCC's per-unit inlining budget goes to the search's
// recursion: with the saving and checking code in the same unit, the search was not inlined
// and a 2048² fit took 0.25 s longer.
#include <cstddef>
#include <nanoflann.hpp>
#include <string>
#include <string_view>
#include <vector>

namespace skin::kdtree {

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

// Fixed dimensions (3: CIELAB, 4: CIELAB + blue) let nanoflann keep its per-query distance
// vector on the stack and unroll the metric; -1 is the dynamic form.
template <int Dim>
using Index = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, PointCloud>,
                                                  PointCloud, Dim, std::size_t>;

constexpr std::size_t kLeafSize = 16;

// Appends the built tree to out (layout in docs/formats.md, "Search trees").
template <int Dim>
void save(const Index<Dim>& index, const PointCloud& cloud, std::string& out);
// Reads a saved tree into an index constructed without building, and checks that it is an exact
// search structure over cloud's points; throws skin::Error otherwise.
template <int Dim>
void load(Index<Dim>& index, const PointCloud& cloud, std::string_view bytes);

extern template void save<3>(const Index<3>&, const PointCloud&, std::string&);
extern template void save<4>(const Index<4>&, const PointCloud&, std::string&);
extern template void save<-1>(const Index<-1>&, const PointCloud&, std::string&);
extern template void load<3>(Index<3>&, const PointCloud&, std::string_view);
extern template void load<4>(Index<4>&, const PointCloud&, std::string_view);
extern template void load<-1>(Index<-1>&, const PointCloud&, std::string_view);

}  // namespace skin::kdtree
