#pragma once
// Helpers shared by the mesh files (internal to core/render): index checks, corner lookups and
// raster sizes.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>

#include "core/render/mesh.h"
#include "core/util/error.h"

namespace skin::mesh_detail {

constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();

// Every corner's indices are in range (a UV is required when `needUv`; a normal is optional).
void checkMesh(const Mesh& mesh, const char* what, bool needUv);

inline const Eigen::Vector3d& positionOf(const Mesh& mesh, const Mesh::Corner& c) {
  return mesh.positions[static_cast<std::size_t>(c.position)];
}

// The corner's normal, or the face normal where the corner has none.
inline Eigen::Vector3d normalOf(const Mesh& mesh, const Mesh::Corner& c,
                                const Eigen::Vector3d& face) {
  return c.normal >= 0 ? mesh.normals[static_cast<std::size_t>(c.normal)] : face;
}

inline Eigen::Vector3d faceNormal(const Mesh& mesh, const std::array<Mesh::Corner, 3>& t) {
  const Eigen::Vector3d n = (positionOf(mesh, t[1]) - positionOf(mesh, t[0]))
                                .cross(positionOf(mesh, t[2]) - positionOf(mesh, t[0]));
  const double len = n.norm();
  return len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::UnitZ();
}

inline void checkRasterSize(int width, int height, const char* what) {
  if (width < 1 || height < 1 || width > 65536 || height > 65536)
    fail(what, ": size ", width, " x ", height, " must be between 1 and 65536 on each side");
}

inline double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

}  // namespace skin::mesh_detail
