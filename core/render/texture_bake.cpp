// The texture-space bake: each texel's surface point, normal and size on the mesh.
#include "core/render/scan_convert.h"

namespace skin {

using namespace mesh_detail;

TextureBake bakeTextureSpace(const Mesh& mesh, int width, int height, const JobContext& ctx) {
  checkRasterSize(width, height, "bakeTextureSpace");
  checkMesh(mesh, "bakeTextureSpace", true);

  struct Source {
    std::array<Eigen::Vector3d, 3> position, normal;
    Eigen::Vector3d face;
    double texelMm = 0;
  };
  std::vector<RasterTriangle> raster;
  std::vector<Source> sources;
  raster.reserve(mesh.triangles.size());
  sources.reserve(mesh.triangles.size());
  const double w = width, h = height;
  for (const auto& t : mesh.triangles) {
    RasterTriangle r;
    for (std::size_t k = 0; k < 3; ++k) {
      const Eigen::Vector2d& uv = mesh.uvs[static_cast<std::size_t>(t[k].uv)];
      r.p[k] = {uv.x() * w, (1.0 - uv.y()) * h};
    }
    if (!setUpRasterTriangle(r, width, height)) continue;
    Source s;
    s.face = faceNormal(mesh, t);
    for (std::size_t k = 0; k < 3; ++k) {
      s.position[k] = positionOf(mesh, t[k]);
      s.normal[k] = normalOf(mesh, t[k], s.face);
    }
    const double area3d =
        0.5 * (s.position[1] - s.position[0]).cross(s.position[2] - s.position[0]).norm();
    s.texelMm = std::sqrt(area3d * std::abs(r.invArea2) * 2.0);  // invArea2 = 1 / (2 · UV area)
    raster.push_back(r);
    sources.push_back(s);
  }

  TextureBake bake;
  bake.width = width;
  bake.height = height;
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  bake.position.assign(n, Eigen::Vector3f::Zero());
  bake.normal.assign(n, Eigen::Vector3f::Zero());
  bake.texelMm.assign(n, 0.0f);
  bake.covered.assign(n, 0);
  // A later triangle overwrites an earlier one on overlapping UVs.
  scanTriangles(raster, width, height, ctx,
                [&](std::size_t tri, std::size_t pixel, double b0, double b1, double b2) {
                  const Source& s = sources[tri];
                  const Eigen::Vector3d p =
                      b0 * s.position[0] + b1 * s.position[1] + b2 * s.position[2];
                  Eigen::Vector3d nrm = b0 * s.normal[0] + b1 * s.normal[1] + b2 * s.normal[2];
                  const double len = nrm.norm();
                  nrm = len > 1e-12 ? Eigen::Vector3d(nrm / len) : s.face;
                  bake.position[pixel] = p.cast<float>();
                  bake.normal[pixel] = nrm.cast<float>();
                  bake.texelMm[pixel] = static_cast<float>(s.texelMm);
                  bake.covered[pixel] = 1;
                });
  return bake;
}

}  // namespace skin
