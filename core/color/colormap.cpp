#include "core/color/colormap.h"

#include <algorithm>
#include <cmath>

#include "core/util/error.h"

namespace skin {

namespace {

Vec3 d65White() {
  return Vec3(0.95047, 1.0, 1.08883);
}

}  // namespace

const std::array<std::uint8_t, 3>& Colormap::at(double t) const {
  if (!(t > 0)) return srgb8[0];
  if (t >= 1) return srgb8[255];
  return srgb8[static_cast<std::size_t>(t * 255.0 + 0.5)];
}

Colormap makeColormap(std::string name, std::string description, std::vector<Vec3> controlLab,
                      bool diverging) {
  if (controlLab.size() < 2) fail("colormap '", name, "' needs at least two control points");
  Colormap m;
  m.name = std::move(name);
  m.description = std::move(description);
  m.diverging = diverging;
  m.controlLab = std::move(controlLab);
  // Arc length along the polyline (ΔE76 is the Euclidean distance in CIELAB).
  std::vector<double> length{0.0};
  for (std::size_t i = 1; i < m.controlLab.size(); ++i)
    length.push_back(length.back() + (m.controlLab[i] - m.controlLab[i - 1]).norm());
  if (!(length.back() > 0)) fail("colormap '", m.name, "' has no extent in CIELAB");
  // A diverging map keeps its centre point at t = 0.5: each half is sampled evenly on its own.
  const std::size_t centre = m.controlLab.size() / 2;
  if (diverging && m.controlLab.size() % 2 == 0)
    fail("diverging colormap '", m.name, "' needs an odd number of control points");
  auto pointAt = [&](double s) {
    std::size_t i = 0;
    while (i + 2 < length.size() && s > length[i + 1]) ++i;
    const double span = length[i + 1] - length[i];
    const double u = span > 0 ? std::clamp((s - length[i]) / span, 0.0, 1.0) : 0.0;
    return Vec3(m.controlLab[i] + u * (m.controlLab[i + 1] - m.controlLab[i]));
  };
  for (std::size_t k = 0; k < 256; ++k) {
    const double t = static_cast<double>(k) / 255.0;
    double s = t * length.back();
    if (diverging)
      s = t < 0.5 ? 2 * t * length[centre]
                  : length[centre] + (2 * t - 1) * (length.back() - length[centre]);
    m.lab[k] = pointAt(s);
    const Vec3 rgb = xyzToLinearSrgb(labToXyz(m.lab[k], d65White()));
    const auto bytes = toSrgb8(srgbEncode(rgb.cwiseMax(0.0).cwiseMin(1.0)));
    m.srgb8[k] = {bytes[0], bytes[1], bytes[2]};
  }
  return m;
}

const std::vector<Colormap>& builtinColormaps() {
  // Control points chosen by hand along the hue paths named below, then pulled towards the grey
  // axis until every segment is inside the sRGB gamut.
  static const std::vector<Colormap> maps = {
      makeColormap("lagoon", "sequential, dark blue - teal - green - yellow",
                   {Vec3(16, 38, -40), Vec3(36, 12, -36), Vec3(54, -30, -6), Vec3(73, -31.4, 26.2),
                    Vec3(91, -3.9, 53.7)}),
      makeColormap("ember", "sequential, black - purple - rose - orange - cream",
                   {Vec3(3, 4, -6), Vec3(22, 42, -46), Vec3(45, 58, -8), Vec3(70, 24.5, 21.9),
                    Vec3(97, -2.6, 16.8)}),
      makeColormap("dusk", "sequential, navy - grey - yellow; kind to colour-vision deficiencies",
                   {Vec3(14, 4.9, -25.9), Vec3(52, 0, 0), Vec3(91, -3.5, 52.3)}),
      makeColormap("balance", "diverging, blue - near-white - red, for differences",
                   {Vec3(35, 16.7, -53.8), Vec3(95, 0, 0), Vec3(35, 58, 40)}, true),
  };
  return maps;
}

const Colormap& findColormap(std::string_view name) {
  std::string known;
  for (const Colormap& m : builtinColormaps()) {
    if (m.name == name) return m;
    known += (known.empty() ? "" : ", ") + m.name;
  }
  fail("colormap '", name, "': expected one of ", known);
}

}  // namespace skin
