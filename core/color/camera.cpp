#include "core/color/camera.h"

#include <Eigen/QR>
#include <cmath>

#include "core/spectral/registry.h"
#include "core/util/error.h"

namespace skin {

CameraModel CameraModel::load(std::string_view spec, const WavelengthGrid& grid) {
  const LoadedSpectral loaded = loadSpectral(spec, OutsideRange::Zero);
  if (loaded.table.columns.size() != 3)
    fail(loaded.table.source, ": a camera needs three columns (R, G, B), found ",
         loaded.table.columns.size());
  CameraModel cam;
  cam.name = loaded.table.source;
  cam.grid = grid;
  for (int c = 0; c < 3; ++c) {
    cam.css[c] = resampleColumn(loaded.table, static_cast<std::size_t>(c), grid).values;
    for (double v : cam.css[c])
      if (v < 0) fail(cam.name, ": negative spectral sensitivity ", v, " in channel ", "RGB"[c]);
  }
  return cam;
}

void CameraModel::validate() const {
  requireFinite(exposure, "camera exposure");
  if (!(exposure > 0)) fail(name, ": exposure must be positive, got ", exposure);
  requireFinite(gamma, "camera gamma");
  if (!(gamma.minCoeff() > 0)) fail(name, ": response gamma must be positive");
  if (whiteBalance) {
    requireFinite(*whiteBalance, "white balance");
    if (whiteBalance->minCoeff() < 0) fail(name, ": white-balance gains must not be negative");
  }
  for (int c = 0; c < 3; ++c)
    if (css[c].size() != grid.size()) fail(name, ": channel ", "RGB"[c], " is not on the grid");
}

CameraSensor::CameraSensor(const CameraModel& camera, const Spectrum& illuminant)
    : camera_(camera) {
  camera_.validate();
  if (!(illuminant.grid == camera.grid))
    fail(illuminant.name, ": sampled on ", illuminant.grid.toString(), " but the camera uses ",
         camera.grid.toString());
  const std::size_t n = camera.grid.size();
  double greenWhite = 0;
  for (std::size_t i = 0; i < n; ++i) greenWhite += camera.css[1][i] * illuminant.values[i];
  if (!(greenWhite > 0)) fail(camera.name, ": the green channel sees nothing of ", illuminant.name);
  Vec3 gain = Vec3::Constant(camera.exposure / greenWhite);
  if (camera.whiteBalance) gain = gain.cwiseProduct(*camera.whiteBalance);
  weights_.resize(3, static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c)
      weights_(c, static_cast<Eigen::Index>(i)) = gain[c] * camera.css[c][i] * illuminant.values[i];
}

Vec3 CameraSensor::linearRgb(std::span<const double> reflectance) const {
  if (reflectance.size() != static_cast<std::size_t>(weights_.cols()))
    fail("spectrum has ", reflectance.size(), " samples; the camera grid has ", weights_.cols());
  return weights_ * Eigen::Map<const Eigen::VectorXd>(reflectance.data(), weights_.cols());
}

Vec3 CameraSensor::rgb(std::span<const double> reflectance) const {
  const Vec3 lin = linearRgb(reflectance);
  Vec3 out;
  for (int c = 0; c < 3; ++c) out[c] = std::pow(std::max(0.0, lin[c]), camera_.gamma[c]);
  return out;
}

Mat3 fitRgbToXyzMatrix(std::span<const Vec3> rgb, std::span<const Vec3> xyz) {
  if (rgb.size() != xyz.size())
    fail("camera matrix fit: ", rgb.size(), " RGB but ", xyz.size(), " XYZ");
  if (rgb.size() < 3) fail("camera matrix fit: need at least 3 patches, got ", rgb.size());
  Eigen::MatrixXd A(static_cast<Eigen::Index>(rgb.size()), 3),
      B(static_cast<Eigen::Index>(rgb.size()), 3);
  for (std::size_t j = 0; j < rgb.size(); ++j) {
    requireFinite(rgb[j], "patch RGB");
    requireFinite(xyz[j], "patch XYZ");
    A.row(static_cast<Eigen::Index>(j)) = rgb[j].transpose();
    B.row(static_cast<Eigen::Index>(j)) = xyz[j].transpose();
  }
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(A);
  if (qr.rank() < 3) fail("camera matrix fit: the patch RGB values span fewer than 3 dimensions");
  const Eigen::MatrixXd X = qr.solve(B);  // A·X ≈ B, X = Mᵀ
  return X.transpose();
}

}  // namespace skin
