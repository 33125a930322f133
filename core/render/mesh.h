#pragma once
// Triangle meshes for the renderer (docs/rendering.md "Meshes"): Wavefront OBJ with UVs, a
// texture-space bake (each texel's surface point, normal and size in mm, for scattering in
// texture space), a camera-view rasteriser, and a bounding-volume hierarchy for shadow and
// occlusion rays. Units are millimetres.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/jobs/job.h"

namespace skin {

struct Mesh {
  struct Corner {
    int position = -1, uv = -1, normal = -1;  // indices into the arrays below
  };
  std::vector<Eigen::Vector3d> positions;  // mm
  std::vector<Eigen::Vector2d> uvs;        // OBJ convention: v = 0 at the bottom of the texture
  std::vector<Eigen::Vector3d> normals;    // unit length
  std::vector<std::array<Corner, 3>> triangles;
};

// Reads an OBJ (v, vt, vn, f with v/vt or v/vt/vn corners; polygons are fan-triangulated; other
// statements are ignored). Positions are multiplied by `unitMm` (the file's unit in mm).
// Normals are computed (area-weighted per position) when the file has none. Throws skin::Error
// naming the file (and line where there is one) for: a missing or unreadable file, a malformed
// number or index, an index out of range, no faces, a face corner without a UV ("missing UVs"),
// and a non-manifold mesh (an edge shared by more than two triangles, naming its two vertices).
Mesh loadObj(const std::filesystem::path& path, double unitMm = 1.0);
// Writes v/vt/vn/f (atomic: temporary file, then rename).
void writeObj(const std::filesystem::path& path, const Mesh& mesh);

// A grid mesh over a height map: one vertex per pixel centre at (x·pitch, y·pitch, height),
// x to the right, y down the image rows mapped to −y in 3D so the mesh faces +z; UVs cover the
// image exactly (texel centres), normals from the surface. Heights in mm, row-major.
Mesh meshFromHeightMap(const std::vector<float>& heightMm, int width, int height, double pitchMm);

// Texture-space bake at width × height texels; texel (x, y) has its centre at
// u = (x + 0.5)/width, v = 1 − (y + 0.5)/height (row 0 at the top of the image, as the map
// bundle's rows). For each texel a triangle covers: the interpolated surface position and unit
// normal, and texelMm, the texel's size on the surface (√(3D area / UV area of the triangle,
// in texels)): the local scale of texture space, so that scattering distances in mm can be
// converted to texels (UV stretch). Texels no triangle covers have covered = 0.
struct TextureBake {
  int width = 0, height = 0;
  std::vector<Eigen::Vector3f> position, normal;
  std::vector<float> texelMm;
  std::vector<std::uint8_t> covered;
};
TextureBake bakeTextureSpace(const Mesh& mesh, int width, int height, const JobContext& ctx = {});

// A pinhole camera (fovYDeg > 0) or an orthographic one (fovYDeg == 0, orthoHeightMm tall).
struct ViewCamera {
  Eigen::Vector3d eye{0, 0, 1000}, target{0, 0, 0}, up{0, 1, 0};
  double fovYDeg = 20, orthoHeightMm = 200;
  int width = 512, height = 512;
};
// A camera that frames the mesh's bounding sphere, looking at its centre from the +z side
// rotated by yaw (about +y) and pitch (about +x), in degrees.
ViewCamera frameMesh(const Mesh& mesh, double yawDeg, double pitchDeg, int width, int height,
                     double fovYDeg = 20);

// What each camera pixel sees (z-buffered, one sample at the pixel centre): the UV, surface
// position and interpolated unit normal (facing the camera), covered = 0 where nothing is hit.
struct ViewRaster {
  int width = 0, height = 0;
  std::vector<Eigen::Vector2f> uv;
  std::vector<Eigen::Vector3f> position, normal;
  std::vector<std::uint8_t> covered;
};
ViewRaster rasterizeView(const Mesh& mesh, const ViewCamera& camera, const JobContext& ctx = {});

// Occlusion queries against the mesh's triangles (median-split BVH).
class MeshBvh {
 public:
  explicit MeshBvh(const Mesh& mesh);
  // True when a triangle is hit at a distance in (epsilonMm, maxDistanceMm) along the unit
  // direction from origin.
  bool occluded(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                double maxDistanceMm, double epsilonMm = 1e-3) const;

 private:
  struct Node {
    Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
    int left = -1, right = -1;  // children, or -1 for a leaf
    int first = 0, count = 0;   // leaf: triangles [first, first + count) of order_
  };
  std::vector<std::array<Eigen::Vector3d, 3>> triangles_;
  std::vector<int> order_;
  std::vector<Node> nodes_;
};

}  // namespace skin
