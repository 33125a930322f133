// The camera view of a mesh: framing, near-plane clipping, projection and a z-buffered raster.
#include <Eigen/Geometry>

#include "core/render/scan_convert.h"

namespace skin {

using namespace mesh_detail;

ViewCamera frameMesh(const Mesh& mesh, double yawDeg, double pitchDeg, int width, int height,
                     double fovYDeg) {
  checkRasterSize(width, height, "frameMesh");
  if (mesh.positions.empty()) fail("frameMesh: the mesh has no vertices");
  if (!std::isfinite(yawDeg) || !std::isfinite(pitchDeg))
    fail("frameMesh: yaw and pitch must be finite, got ", yawDeg, " and ", pitchDeg);
  if (!(fovYDeg >= 0 && fovYDeg < 180))
    fail("frameMesh: the vertical field of view must be in [0, 180) degrees, got ", fovYDeg);
  Eigen::Vector3d lo = mesh.positions[0], hi = mesh.positions[0];
  for (const auto& p : mesh.positions) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  double radius = 0.5 * (hi - lo).norm();
  if (!(radius > 0)) radius = 1.0;  // a single point: any finite view

  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(pitchDeg * kPi / 180, Eigen::Vector3d::UnitX()).toRotationMatrix() *
      Eigen::AngleAxisd(yawDeg * kPi / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Vector3d direction = rotation * Eigen::Vector3d::UnitZ();
  const double aspect = static_cast<double>(width) / static_cast<double>(height);

  ViewCamera cam;
  cam.width = width;
  cam.height = height;
  cam.fovYDeg = fovYDeg;
  cam.target = centre;
  cam.up = rotation * Eigen::Vector3d::UnitY();  // Ry leaves +y alone: the pitch alone
  // The view that shows the sphere's diameter along the narrower image side.
  cam.orthoHeightMm = 2 * radius * std::max(1.0, 1.0 / aspect);
  double distance = 0;
  if (fovYDeg > 0) {
    const double halfY = 0.5 * fovYDeg * kPi / 180;
    const double halfX = std::atan(std::tan(halfY) * aspect);
    distance = radius / std::sin(std::min(halfY, halfX));
  } else {
    distance = 4 * radius;  // orthographic: anywhere outside the sphere
  }
  cam.eye = centre + distance * direction;
  return cam;
}

namespace {

// The camera's frame and projection; throws naming what is wrong with the camera.
struct ViewBasis {
  bool perspective = true;
  Eigen::Vector3d forward, right, up;
  double cx = 0, cy = 0, focal = 0, orthoScale = 0;
};

ViewBasis viewBasis(const ViewCamera& camera) {
  ViewBasis b;
  b.perspective = camera.fovYDeg > 0;
  if (!(camera.fovYDeg >= 0 && camera.fovYDeg < 180))
    fail("rasterizeView: the vertical field of view must be in [0, 180) degrees, got ",
         camera.fovYDeg);
  if (!b.perspective && !(camera.orthoHeightMm > 0 && std::isfinite(camera.orthoHeightMm)))
    fail("rasterizeView: an orthographic camera needs a positive height, got ",
         camera.orthoHeightMm, " mm");
  if (!camera.eye.allFinite() || !camera.target.allFinite() || !camera.up.allFinite())
    fail("rasterizeView: the camera's eye, target and up must be finite");
  const Eigen::Vector3d toTarget = camera.target - camera.eye;
  if (!(toTarget.norm() > 0)) fail("rasterizeView: the camera's eye and target coincide");
  b.forward = toTarget.normalized();
  const Eigen::Vector3d sideRaw = b.forward.cross(camera.up);
  if (!(sideRaw.norm() > 1e-12 * camera.up.norm()) || !(camera.up.norm() > 0))
    fail("rasterizeView: the camera's up vector is zero or along the view direction");
  b.right = sideRaw.normalized();
  b.up = b.right.cross(b.forward);
  b.cx = 0.5 * camera.width;
  b.cy = 0.5 * camera.height;
  b.focal = b.perspective ? b.cy / std::tan(0.5 * camera.fovYDeg * kPi / 180) : 0.0;
  b.orthoScale = b.perspective ? 0.0 : camera.height / camera.orthoHeightMm;
  return b;
}

struct Vertex {
  Eigen::Vector3d view;  // right, up, depth
  Eigen::Vector3d position, normal;
  Eigen::Vector2d uv;
};
struct Source {
  std::array<Vertex, 3> v;
  Eigen::Vector3d face;
};

// Points closer than this (or behind the eye) are clipped away.
constexpr double kNearMm = 1e-3;

// Every triangle in view coordinates, clipped at the near plane and projected to the raster.
void clipAndProject(const Mesh& mesh, const ViewCamera& camera, const ViewBasis& b,
                    std::vector<RasterTriangle>& raster, std::vector<Source>& sources) {
  auto lerp = [](const Vertex& x, const Vertex& y, double s) {
    return Vertex{x.view + s * (y.view - x.view), x.position + s * (y.position - x.position),
                  x.normal + s * (y.normal - x.normal), x.uv + s * (y.uv - x.uv)};
  };
  auto project = [&](const Eigen::Vector3d& v) -> Eigen::Vector2d {
    if (b.perspective) return {b.cx + b.focal * v.x() / v.z(), b.cy - b.focal * v.y() / v.z()};
    return {b.cx + b.orthoScale * v.x(), b.cy - b.orthoScale * v.y()};
  };
  raster.reserve(mesh.triangles.size());
  sources.reserve(mesh.triangles.size());
  std::vector<Vertex> clipped;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d face = faceNormal(mesh, t);
    std::array<Vertex, 3> in;
    for (std::size_t k = 0; k < 3; ++k) {
      const Eigen::Vector3d& p = positionOf(mesh, t[k]);
      const Eigen::Vector3d q = p - camera.eye;
      in[k] = {{q.dot(b.right), q.dot(b.up), q.dot(b.forward)},
               p,
               normalOf(mesh, t[k], face),
               mesh.uvs[static_cast<std::size_t>(t[k].uv)]};
    }
    // Near-plane clipping (Sutherland-Hodgman against depth >= near): up to a quad, which is
    // fanned. Attributes are affine on the triangle in 3D, so the lerp is exact.
    clipped.clear();
    for (std::size_t k = 0; k < 3; ++k) {
      const Vertex& x = in[k];
      const Vertex& y = in[(k + 1) % 3];
      const bool xIn = x.view.z() >= kNearMm, yIn = y.view.z() >= kNearMm;
      if (xIn) clipped.push_back(x);
      if (xIn != yIn)
        clipped.push_back(lerp(x, y, (kNearMm - x.view.z()) / (y.view.z() - x.view.z())));
    }
    for (std::size_t k = 1; k + 1 < clipped.size(); ++k) {
      Source s{{clipped[0], clipped[k], clipped[k + 1]}, face};
      RasterTriangle r;
      for (std::size_t j = 0; j < 3; ++j) r.p[j] = project(s.v[j].view);
      if (!setUpRasterTriangle(r, camera.width, camera.height)) continue;
      raster.push_back(r);
      sources.push_back(s);
    }
  }
}

}  // namespace

ViewRaster rasterizeView(const Mesh& mesh, const ViewCamera& camera, const JobContext& ctx) {
  checkRasterSize(camera.width, camera.height, "rasterizeView");
  checkMesh(mesh, "rasterizeView", true);
  const ViewBasis basis = viewBasis(camera);
  const bool perspective = basis.perspective;
  std::vector<RasterTriangle> raster;
  std::vector<Source> sources;
  clipAndProject(mesh, camera, basis, raster, sources);

  const int width = camera.width, height = camera.height;
  ViewRaster out;
  out.width = width;
  out.height = height;
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  out.uv.assign(n, Eigen::Vector2f::Zero());
  out.position.assign(n, Eigen::Vector3f::Zero());
  out.normal.assign(n, Eigen::Vector3f::Zero());
  out.covered.assign(n, 0);
  std::vector<double> depth(n, kInf);
  scanTriangles(raster, width, height, ctx,
                [&](std::size_t tri, std::size_t pixel, double b0, double b1, double b2) {
                  const Source& s = sources[tri];
                  // Perspective-correct weights: screen barycentrics over depth.
                  std::array<double, 3> wgt = {b0, b1, b2};
                  double z = 0;
                  if (perspective) {
                    double sum = 0;
                    for (std::size_t k = 0; k < 3; ++k) sum += wgt[k] /= s.v[k].view.z();
                    for (auto& x : wgt) x /= sum;
                  }
                  for (std::size_t k = 0; k < 3; ++k) z += wgt[k] * s.v[k].view.z();
                  if (!(z < depth[pixel])) return;  // ties keep the earlier triangle
                  depth[pixel] = z;
                  Eigen::Vector3d p = Eigen::Vector3d::Zero(), nrm = Eigen::Vector3d::Zero();
                  Eigen::Vector2d uv = Eigen::Vector2d::Zero();
                  for (std::size_t k = 0; k < 3; ++k) {
                    p += wgt[k] * s.v[k].position;
                    nrm += wgt[k] * s.v[k].normal;
                    uv += wgt[k] * s.v[k].uv;
                  }
                  const double len = nrm.norm();
                  nrm = len > 1e-12 ? Eigen::Vector3d(nrm / len) : s.face;
                  // Open meshes are seen from both sides: the normal faces the viewer.
                  const Eigen::Vector3d toViewer = perspective ? Eigen::Vector3d(camera.eye - p)
                                                               : Eigen::Vector3d(-basis.forward);
                  if (nrm.dot(toViewer) < 0) nrm = -nrm;
                  out.uv[pixel] = uv.cast<float>();
                  out.position[pixel] = p.cast<float>();
                  out.normal[pixel] = nrm.cast<float>();
                  out.covered[pixel] = 1;
                });
  return out;
}

}  // namespace skin
