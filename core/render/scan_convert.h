#pragma once
// Scan conversion shared by the texture-space bake and the view rasteriser (internal to
// core/render): pixel centres inside each triangle, with barycentric weights.
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "core/jobs/job.h"
#include "core/render/mesh_util.h"

namespace skin::mesh_detail {

// A triangle in raster units (pixel/texel; centres at +0.5, row 0 at the top).
struct RasterTriangle {
  std::array<Eigen::Vector2d, 3> p;
  double invArea2 = 0;  // 1 / (twice the signed area)
  double pad = 0;       // how far beyond its edges the barycentric epsilon accepts a centre
  int rowLo = 0, rowHi = -1;
};

// Centres on a shared edge must not fall through the crack between two triangles.
constexpr double kBaryEpsilon = 1e-7;
constexpr int kRowsPerBlock = 8;

// False for triangles without area or wholly off the raster.
inline bool setUpRasterTriangle(RasterTriangle& t, int width, int height) {
  const double area2 = cross2(t.p[1] - t.p[0], t.p[2] - t.p[0]);
  if (!std::isfinite(area2) || std::abs(area2) < 1e-12) return false;
  t.invArea2 = 1.0 / area2;
  double loX = kInf, hiX = -kInf, loY = kInf, hiY = -kInf;
  for (const auto& q : t.p) {
    loX = std::min(loX, q.x()), hiX = std::max(hiX, q.x());
    loY = std::min(loY, q.y()), hiY = std::max(hiY, q.y());
  }
  t.pad = 2 * kBaryEpsilon * std::max(hiX - loX, hiY - loY) + 1e-9;
  if (hiX + t.pad < 0.5 || loX - t.pad > width - 0.5) return false;
  if (hiY + t.pad < 0.5 || loY - t.pad > height - 0.5) return false;
  // Clamped before the cast: far-off vertices must not overflow an int.
  const double rowLo = std::ceil(loY - 0.5 - t.pad), rowHi = std::floor(hiY - 0.5 + t.pad);
  t.rowLo = static_cast<int>(std::clamp(rowLo, 0.0, static_cast<double>(height - 1)));
  t.rowHi = static_cast<int>(std::clamp(rowHi, 0.0, static_cast<double>(height - 1)));
  return t.rowLo <= t.rowHi;
}

// Calls visit(triangle, pixel, b0, b1, b2) for every pixel centre each triangle covers. Rows
// are independent (parallel over blocks of rows, each block scanning only the triangles that
// reach it), and within a pixel the triangles come in list order: deterministic.
template <class Visit>
void scanTriangles(const std::vector<RasterTriangle>& tris, int width, int height,
                   const JobContext& ctx, Visit visit) {
  const auto blocks = static_cast<std::size_t>((height + kRowsPerBlock - 1) / kRowsPerBlock);
  std::vector<std::size_t> start(blocks + 1, 0);
  for (const auto& t : tris)
    for (int b = t.rowLo / kRowsPerBlock; b <= t.rowHi / kRowsPerBlock; ++b)
      ++start[static_cast<std::size_t>(b) + 1];
  for (std::size_t b = 0; b < blocks; ++b) start[b + 1] += start[b];
  std::vector<std::size_t> cursor(start.begin(), start.end() - 1), list(start.back());
  for (std::size_t i = 0; i < tris.size(); ++i)
    for (int b = tris[i].rowLo / kRowsPerBlock; b <= tris[i].rowHi / kRowsPerBlock; ++b)
      list[cursor[static_cast<std::size_t>(b)]++] = i;

  parallelFor(
      blocks,
      [&](std::size_t begin, std::size_t end) {
        for (std::size_t b = begin; b < end; ++b) {
          const int y0 = static_cast<int>(b) * kRowsPerBlock;
          const int y1 = std::min(height, y0 + kRowsPerBlock);
          for (int y = y0; y < y1; ++y) {
            const double cy = y + 0.5;
            for (std::size_t k = start[b]; k < start[b + 1]; ++k) {
              const RasterTriangle& t = tris[list[k]];
              if (y < t.rowLo || y > t.rowHi) continue;
              // The span of this row inside the triangle: where the centre line meets its edges.
              double lo = kInf, hi = -kInf;
              for (int e = 0; e < 3; ++e) {
                const Eigen::Vector2d& a = t.p[static_cast<std::size_t>(e)];
                const Eigen::Vector2d& c = t.p[static_cast<std::size_t>((e + 1) % 3)];
                if (cy < std::min(a.y(), c.y()) - t.pad || cy > std::max(a.y(), c.y()) + t.pad)
                  continue;
                const double dy = c.y() - a.y();
                if (std::abs(dy) > 1e-12) {
                  const double s = std::clamp((cy - a.y()) / dy, 0.0, 1.0);
                  const double x = a.x() + s * (c.x() - a.x());
                  lo = std::min(lo, x), hi = std::max(hi, x);
                } else {
                  lo = std::min({lo, a.x(), c.x()}), hi = std::max({hi, a.x(), c.x()});
                }
              }
              if (lo > hi) continue;
              const double x0 =
                  std::clamp(std::ceil(lo - 0.5 - t.pad), 0.0, static_cast<double>(width));
              const double x1 = std::clamp(std::floor(hi - 0.5 + t.pad), -1.0, width - 1.0);
              for (int x = static_cast<int>(x0); x <= static_cast<int>(x1); ++x) {
                const Eigen::Vector2d q(x + 0.5, cy);
                double b0 = cross2(t.p[1] - q, t.p[2] - q) * t.invArea2;
                double b1 = cross2(t.p[2] - q, t.p[0] - q) * t.invArea2;
                double b2 = 1.0 - b0 - b1;
                if (b0 < -kBaryEpsilon || b1 < -kBaryEpsilon || b2 < -kBaryEpsilon) continue;
                // Centres just outside an edge are taken as on it: no extrapolation.
                b0 = std::max(b0, 0.0), b1 = std::max(b1, 0.0), b2 = std::max(b2, 0.0);
                const double sum = b0 + b1 + b2;
                const std::size_t pixel =
                    static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                    static_cast<std::size_t>(x);
                visit(list[k], pixel, b0 / sum, b1 / sum, b2 / sum);
              }
            }
          }
        }
      },
      ctx, 1);
}

}  // namespace skin::mesh_detail
